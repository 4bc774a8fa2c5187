"""Number formatting in APA style (7th ed.): no leading zero where a value cannot exceed 1."""

from __future__ import annotations

import math

__all__ = [
    "est_decimals",
    "fmt_bounded",
    "fmt_ci",
    "fmt_df",
    "fmt_est",
    "fmt_p",
    "fmt_rank",
    "fmt_stat",
    "p_phrase",
]


def _bad(x: float | None) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def fmt_p(p: float | None) -> str:
    """A p-value without leading zero: ``.045``, ``< .001``, ``> .999``."""
    if _bad(p):
        return "n/a"
    if p < 0.001:
        return "< .001"
    if p > 0.999:
        return "> .999"
    return f"{p:.3f}".lstrip("0")


def p_phrase(p: float | None, name: str = "p") -> str:
    """``p = .045`` or ``p < .001``."""
    text = fmt_p(p)
    if text[0] in "<>":
        return f"{name} {text}"
    return f"{name} = {text}"


def fmt_stat(x: float | None, digits: int = 2) -> str:
    """A test statistic or effect size that may exceed 1 (t, F, chi2, d): two decimals."""
    if _bad(x):
        return "n/a"
    return f"{x:.{digits}f}"


def fmt_bounded(x: float | None, digits: int = 2) -> str:
    """A value in [-1, 1] (eta squared, epsilon, r): two decimals, no leading zero."""
    if _bad(x):
        return "n/a"
    text = f"{x:.{digits}f}"
    if text.startswith("-0"):
        return "-" + text[2:]
    return text[1:] if text.startswith("0") else text


def fmt_df(df: float | None) -> str:
    """Degrees of freedom: integers as such, corrected (fractional) ones with two decimals."""
    if _bad(df):
        return "n/a"
    if abs(df - round(df)) < 1e-9:
        return str(round(df))
    return f"{df:.2f}"


def est_decimals(*values) -> int:
    """Decimals that show values of this magnitude: 2, more when the largest is below 0.1.

    One count for a whole table (or reading) keeps a mean and its CI in the same precision.
    """
    flat = [abs(float(v)) for vs in values for v in (vs if hasattr(vs, "__iter__") else [vs])]
    flat = [v for v in flat if v > 0 and math.isfinite(v)]
    if not flat:
        return 2
    return max(2, min(8, -math.floor(math.log10(max(flat))) + 1))


def fmt_est(x: float | None, decimals: int | None = None) -> str:
    """An estimate in the metric's units, with ``decimals`` (default: from its magnitude)."""
    if _bad(x):
        return "n/a"
    if decimals is None:
        decimals = est_decimals(x)
    return f"{x:.{decimals}f}"


def fmt_ci(lo: float | None, hi: float | None, decimals: int | None = None) -> str:
    """``[lo, hi]`` in the metric's units."""
    if decimals is None:
        decimals = est_decimals(lo, hi)
    return f"[{fmt_est(lo, decimals)}, {fmt_est(hi, decimals)}]"


def fmt_rank(x: float | None) -> str:
    """A rank sum (Wilcoxon W): an integer, or one decimal for tied half ranks."""
    if _bad(x):
        return "n/a"
    return str(round(x)) if abs(x - round(x)) < 1e-9 else f"{x:.1f}"
