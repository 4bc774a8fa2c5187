"""Renderers: rich (console), markdown, and flat records for csv/json export."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .fmt import est_decimals, fmt_bounded, fmt_ci, fmt_df, fmt_est, fmt_p, fmt_rank, fmt_stat
from .result import AnalysisResult

__all__ = ["format_table", "to_markdown", "to_records", "to_rich"]

_P = {"p", "p_unc", "p_corr", "p_GG"}
_BOUNDED = {"eta_p2", "eps_GG", "r_rb"}
_STAT = {"F", "t", "W", "z", "chi2", "d_z"}
_DF = {"df", "df1", "df2", "df1_GG", "df2_GG"}
_INT = {"n", "n_nonzero"}
_PCT = {"pct_change", "M_pct", "SD_pct"}
_FRACTION = {"M_in", "SD_in", "M_above", "M_below"}
# Shown in records, left out on screen where the row label already says it.
_HIDDEN = {"posthoc": ("A", "B", "SD_diff"), "paired_t": ("SD_diff",)}
_TEXT_COLUMNS = {"A", "B", "first", "second", "component", "term", "quantity"}
_HEADERS = {
    "eta_p2": "eta_p^2",
    "eps_GG": "eps (GG)",
    "df1_GG": "df1 (GG)",
    "df2_GG": "df2 (GG)",
    "p_GG": "p (GG)",
    "p_unc": "p (unc.)",
    "p_corr": "p (corr.)",
    "corrected": "GG",
    "significant": "",
    "pct_change": "change",
    "M_pct": "M own change",
    "SD_pct": "SD own change",
    "M_in": "in band",
    "SD_in": "SD",
    "M_above": "above",
    "M_below": "below",
    "r_rb": "r",
}


def _bad(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(
        v, bool | np.bool_
    )


def _cell(column: str, v: Any, kind: str, dec: int | None = None) -> str:
    if isinstance(v, bool | np.bool_):
        if column == "significant":
            return "*" if v else ""
        return "yes" if v else ""
    if not _is_number(v):
        return str(v)
    v = float(v)
    if _bad(v):
        return ""
    if column in _P:
        return fmt_p(v)
    if column == "W":
        return fmt_rank(v) if kind == "wilcoxon" else fmt_bounded(v)
    if column in _BOUNDED:
        return fmt_bounded(v)
    if column in _STAT:
        return fmt_stat(v)
    if column in _DF:
        return fmt_df(v)
    if column in _INT:
        return str(round(v))
    if column in _PCT:
        return f"{v:+.1f} %" if column != "SD_pct" else f"{v:.1f} %"
    if column in _FRACTION:
        return f"{100 * v:.1f} %"
    return fmt_est(v, dec)


def _special(column: str) -> bool:
    return column in _P | _BOUNDED | _STAT | _DF | _INT | _PCT | _FRACTION | {"W"}


def format_table(table: pd.DataFrame, ci: float = 0.95, kind: str = "") -> pd.DataFrame:
    """A result table as strings, CI bounds joined into one ``95% CI`` column.

    Parameters
    ----------
    table : pandas.DataFrame
        A table of an :class:`AnalysisResult`.
    ci : float
        Confidence level, for the CI column's header.
    kind : str
        The analysis type (fractions of ``fraction_in_band`` show as percent).

    Returns
    -------
    pandas.DataFrame
        Same rows, string cells, display headers.
    """
    out: dict[str, list[str]] = {}
    ci_name = f"{ci * 100:g}% CI"
    cols = [c for c in table.columns if c not in _HIDDEN.get(kind, ())]
    est = [
        c
        for c in cols
        if not _special(c) and not c.endswith("_pct") and _is_number_column(table[c])
    ]
    dec = est_decimals(*(table[c].to_numpy(float) for c in est))
    for c in cols:
        if c in ("CI_high", "CI_high_pct"):
            continue
        if c in ("CI_low", "CI_low_pct"):
            hi = "CI_high" if c == "CI_low" else "CI_high_pct"
            if kind == "fraction_in_band" or c == "CI_low_pct":
                scale = 100.0 if kind == "fraction_in_band" else 1.0
                texts = [
                    f"[{scale * lo:.1f}, {scale * h:.1f}] %"
                    for lo, h in zip(table[c], table[hi], strict=True)
                ]
            else:
                texts = [fmt_ci(lo, h, dec) for lo, h in zip(table[c], table[hi], strict=True)]
            bad = [_bad(lo) for lo in table[c].tolist()]
            out[ci_name + ("" if c == "CI_low" else " (own)")] = [
                "" if b else t for b, t in zip(bad, texts, strict=True)
            ]
            continue
        out[_HEADERS.get(c, c)] = [_cell(c, v, kind, dec) for v in table[c].tolist()]
    return pd.DataFrame(out)


def _is_number_column(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def _row_significant(result: AnalysisResult) -> tuple[set[str], str | None]:
    """Labels of significant rows of the main table, and the label column."""
    if not result.tables:
        return set(), None
    main = next(iter(result.tables.values()))
    if main.empty or "significant" not in main.columns:
        return set(), None
    label = main.columns[0]
    return {str(v) for v in main.loc[main["significant"].astype(bool), label]}, label


def _apa_marked(result: AnalysisResult) -> list[tuple[str, bool]]:
    sig, _ = _row_significant(result)
    # A reading is "label: statistics"; match the whole label ("gap" is not "gap:estimator").
    return [(line, any(line.startswith(f"{s}: ") for s in sig)) for line in result.apa]


def _comparison_strings(result: AnalysisResult) -> pd.DataFrame:
    comp = result.reported_comparison()
    rows = []
    for r in comp.itertuples():
        column = r.quantity.rsplit(":", 1)[-1]
        paper = r.paper if isinstance(r.paper, str) else _cell(column, r.paper, result.kind)
        ours = "n/a" if _bad(r.ours) else _cell(column, r.ours, result.kind)
        rows.append({"quantity": r.quantity, "paper": paper, "ours": ours})
    return pd.DataFrame(rows, columns=["quantity", "paper", "ours"])


def to_rich(result: AnalysisResult):
    """A rich renderable of one result: tables, APA readings, paper values, notes.

    Significant rows are bold and marked ``*`` (p < alpha); where the study file gives the
    paper's values, a small table shows them beside ours.

    Parameters
    ----------
    result : AnalysisResult

    Returns
    -------
    rich.console.Group
    """
    from rich import box
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    parts: list[Any] = [Text(result.title, style="bold underline")]
    if result.error:
        parts.append(Text(f"failed: {result.error}", style="bold red"))
        return Group(*parts)
    ci = getattr(result.spec, "ci", 0.95)
    alpha = getattr(result.spec, "alpha", 0.05)
    for i, (name, table) in enumerate(result.tables.items()):
        if table.empty:
            continue
        shown = format_table(table, ci, result.kind)
        rt = Table(
            title=None if i == 0 else name,
            title_justify="left",
            box=box.SIMPLE_HEAD,
            show_edge=False,
            pad_edge=False,
        )
        for j, c in enumerate(shown.columns):
            left = j == 0 or c in _TEXT_COLUMNS
            rt.add_column(str(c), justify="left" if left else "right", no_wrap=True)
        sig = table["significant"].astype(bool).tolist() if "significant" in table else []
        for k, row in enumerate(shown.itertuples(index=False)):
            rt.add_row(*map(str, row), style="bold" if sig and sig[k] else None)
        parts.append(rt)
    for line, significant in _apa_marked(result):
        parts.append(
            Text(
                f"  {line}" + (" *" if significant else ""),
                style="bold green" if significant else "",
            )
        )
    comp = _comparison_strings(result)
    if not comp.empty:
        ct = Table(
            title="paper vs ours",
            title_justify="left",
            box=box.SIMPLE_HEAD,
            show_edge=False,
            pad_edge=False,
        )
        for c in comp.columns:
            ct.add_column(c, justify="left" if c == "quantity" else "right")
        for row in comp.itertuples(index=False):
            ct.add_row(*row)
        parts.append(ct)
    if any(_row_significant(result)[0]):
        parts.append(Text(f"  * p < {fmt_bounded(alpha)}", style="dim"))
    for note in result.notes:
        parts.append(Text(f"  Note: {note}", style="dim italic"))
    return Group(*parts)


def _md_table(shown: pd.DataFrame) -> list[str]:
    def esc(s: Any) -> str:
        return str(s).replace("|", "\\|")

    head = "| " + " | ".join(esc(c) for c in shown.columns) + " |"
    rule = "|" + "|".join("---" for _ in shown.columns) + "|"
    body = ["| " + " | ".join(esc(v) for v in row) + " |" for row in shown.itertuples(index=False)]
    return [head, rule, *body]


def to_markdown(results: Sequence[AnalysisResult]) -> str:
    """All results as markdown: a heading, pipe tables, APA bullets and notes per analysis.

    Parameters
    ----------
    results : sequence of AnalysisResult

    Returns
    -------
    str
    """
    lines: list[str] = []
    for result in results:
        lines += [f"### {result.title}", ""]
        if result.error:
            lines += [f"**Failed:** {result.error}", ""]
            continue
        ci = getattr(result.spec, "ci", 0.95)
        for i, (name, table) in enumerate(result.tables.items()):
            if table.empty:
                continue
            if i > 0:
                lines += [f"*{name}*", ""]
            lines += [*_md_table(format_table(table, ci, result.kind)), ""]
        for line, significant in _apa_marked(result):
            lines.append(f"- {line}" + (" \\*" if significant else ""))
        if result.apa:
            lines.append("")
        comp = _comparison_strings(result)
        if not comp.empty:
            lines += ["*paper vs ours*", "", *_md_table(comp), ""]
        if _row_significant(result)[0]:
            alpha = getattr(result.spec, "alpha", 0.05)
            lines += [f"\\* p < {fmt_bounded(alpha)}", ""]
        for note in result.notes:
            lines.append(f"> Note: {note}  ")
        if result.notes:
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def to_records(results: Sequence[AnalysisResult]) -> list[dict[str, Any]]:
    """Flat rows for csv/json export.

    Every row has ``analysis`` (position), ``title``, ``kind`` and ``table``; table rows add their
    columns (raw numbers, NaN as None); readings, notes, paper values and errors are rows with
    ``table`` = ``apa``/``note``/``reported``/``error`` and a ``text`` (or quantity) column.

    Parameters
    ----------
    results : sequence of AnalysisResult

    Returns
    -------
    list of dict
    """
    records: list[dict[str, Any]] = []
    for pos, result in enumerate(results):
        base = {
            "analysis": result.index if result.index is not None else pos,
            "title": result.title,
            "kind": result.kind,
        }
        if result.error:
            records.append({**base, "table": "error", "text": result.error})
            continue
        for name, table in result.tables.items():
            for row in table.to_dict(orient="records"):
                records.append({**base, "table": name, **{k: _plain(v) for k, v in row.items()}})
        records += [{**base, "table": "apa", "text": line} for line in result.apa]
        for r in result.reported_comparison().itertuples():
            records.append(
                {
                    **base,
                    "table": "reported",
                    "quantity": r.quantity,
                    "paper": _plain(r.paper),
                    "ours": _plain(r.ours),
                }
            )
        records += [{**base, "table": "note", "text": note} for note in result.notes]
    return records
