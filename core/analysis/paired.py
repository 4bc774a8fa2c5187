"""Paired comparisons: t-test (scipy ``ttest_rel``) and Wilcoxon signed-rank (scipy ``wilcoxon``).

Effect sizes written here because scipy has none: d_z = mean(diff) / SD(diff) (Cohen, 1988;
Lakens, 2013) for the t-test, and the matched-pairs rank-biserial correlation
r = (R+ - R-) / (R+ + R-) over the non-zero differences (King, Rosopa & Minium, 2011) for
Wilcoxon.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from scipy import stats

from .blocks import Pair
from .fmt import est_decimals, fmt_bounded, fmt_ci, fmt_est, fmt_rank, fmt_stat, p_phrase

__all__ = ["paired_t_row", "paired_t_table", "wilcoxon_row", "wilcoxon_table"]


def paired_t_row(
    x: np.ndarray, y: np.ndarray, level: float, alternative: str = "two-sided"
) -> dict:
    """Paired t-test of y - x.

    Returns
    -------
    dict
        ``n``, ``M_diff``, ``SD_diff``, ``CI_low``/``CI_high`` (two-sided, at ``level``), ``t``,
        ``df``, ``p``, ``d_z``.
    """
    d = np.asarray(y, float) - np.asarray(x, float)
    n = d.size
    if n < 2:
        return {
            "n": n,
            "M_diff": float(d.mean()) if n else np.nan,
            "SD_diff": np.nan,
            "CI_low": np.nan,
            "CI_high": np.nan,
            "t": np.nan,
            "df": np.nan,
            "p": np.nan,
            "d_z": np.nan,
        }
    m, sd = float(d.mean()), float(d.std(ddof=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = stats.ttest_rel(y, x, alternative=alternative)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * sd / np.sqrt(n))
    return {
        "n": n,
        "M_diff": m,
        "SD_diff": sd,
        "CI_low": m - half,
        "CI_high": m + half,
        "t": float(res.statistic),
        "df": float(n - 1),
        "p": float(res.pvalue),
        "d_z": m / sd if sd > 0 else np.nan,
    }


def t_phrase(row, level: float, p_value: float, p_name: str = "p", dec: int | None = None) -> str:
    """``M_diff = 0.12, 95% CI [0.03, 0.21], t(19) = 2.85, p = .010, d_z = 0.64``."""
    if dec is None:
        dec = est_decimals(row["M_diff"], row["CI_low"], row["CI_high"])
    return (
        f"M_diff = {fmt_est(row['M_diff'], dec)}, {level * 100:g}% CI "
        f"{fmt_ci(row['CI_low'], row['CI_high'], dec)}, t({row['df']:.0f}) = "
        f"{fmt_stat(row['t'])}, {p_phrase(p_value, p_name)}, d_z = {fmt_stat(row['d_z'])}"
    )


def paired_t_table(
    pairs: list[Pair], *, level: float, alpha: float, alternative: str
) -> tuple[pd.DataFrame, list[str]]:
    """One paired t-test per pair (second minus first), with APA readings."""
    rows = []
    for p in pairs:
        r = paired_t_row(p.x, p.y, level, alternative)
        row = {
            "comparison": p.label,
            "first": p.first,
            "second": p.second,
            "M_first": float(np.mean(p.x)) if p.x.size else np.nan,
            "M_second": float(np.mean(p.y)) if p.y.size else np.nan,
            **r,
            "significant": bool(r["p"] < alpha),
        }
        rows.append(row)
    table = pd.DataFrame(rows)
    dec = est_decimals(table["M_first"], table["M_second"], table["M_diff"]) if rows else 2
    apa = [f"{r['comparison']}: {t_phrase(r, level, r['p'], dec=dec)}" for r in rows]
    return table, apa


def wilcoxon_row(x: np.ndarray, y: np.ndarray, alternative: str = "two-sided") -> dict:
    """Wilcoxon signed-rank test of y - x (zero differences dropped, scipy's default).

    Returns
    -------
    dict
        ``n`` (pairs), ``n_nonzero``, ``Mdn_diff``, ``W``, ``p``, ``r_rb``.
    """
    d = np.asarray(y, float) - np.asarray(x, float)
    nz = d[d != 0]
    out = {
        "n": int(d.size),
        "n_nonzero": int(nz.size),
        "Mdn_diff": float(np.median(d)) if d.size else np.nan,
        "W": np.nan,
        "p": np.nan,
        "r_rb": np.nan,
    }
    if nz.size == 0:
        return out
    ranks = stats.rankdata(np.abs(nz))
    r_plus, r_minus = ranks[nz > 0].sum(), ranks[nz < 0].sum()
    out["r_rb"] = float((r_plus - r_minus) / (r_plus + r_minus))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = stats.wilcoxon(y, x, alternative=alternative)
    out["W"], out["p"] = float(res.statistic), float(res.pvalue)
    return out


def wilcoxon_table(
    pairs: list[Pair], *, alpha: float, alternative: str
) -> tuple[pd.DataFrame, list[str]]:
    """One Wilcoxon signed-rank test per pair (second minus first), with APA readings."""
    rows, apa = [], []
    for p in pairs:
        r = wilcoxon_row(p.x, p.y, alternative)
        row = {
            "comparison": p.label,
            "first": p.first,
            "second": p.second,
            "Mdn_first": float(np.median(p.x)) if p.x.size else np.nan,
            "Mdn_second": float(np.median(p.y)) if p.y.size else np.nan,
            **r,
            "significant": bool(r["p"] < alpha),
        }
        rows.append(row)
        apa.append(
            f"{p.label}: Mdn_diff = {fmt_est(r['Mdn_diff'])}, W = {fmt_rank(r['W'])}, "
            f"{p_phrase(r['p'])}, r = {fmt_bounded(r['r_rb'])}, n = {r['n_nonzero']}"
        )
    return pd.DataFrame(rows), apa
