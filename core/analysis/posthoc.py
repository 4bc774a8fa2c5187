"""Post-hoc pairwise paired t-tests between cells, Bonferroni- or Holm-corrected.

The t-tests are scipy's; the correction is statsmodels' ``multipletests``. A row ``A - B``
tests the difference A minus B, as pingouin, SPSS and JASP do. Confidence intervals of the
differences are not corrected for multiplicity (said in the output).
"""

from __future__ import annotations

from itertools import combinations

import pandas as pd
from statsmodels.stats.multitest import multipletests

from .fmt import est_decimals
from .paired import paired_t_row, t_phrase
from .result import AnalysisError
from .table import CELL, VALUE, Cells, complete_wide

__all__ = ["posthoc_table"]


def posthoc_table(
    cells: Cells,
    subject: str,
    *,
    pairs: list[tuple[str, str]] | None,
    correction: str,
    missing: str,
    alpha: float,
    level: float,
) -> tuple[pd.DataFrame, list[str], list[str]]:
    """Pairwise tests between cells.

    Returns
    -------
    table : pandas.DataFrame
        One row per pair: ``contrast``, ``A``, ``B``, ``n``, ``M_A``, ``M_B``, ``M_diff``,
        ``SD_diff``, ``CI_low``, ``CI_high``, ``t``, ``df``, ``p_unc``, ``p_corr``, ``d_z``,
        ``significant`` (p_corr < alpha).
    apa : list of str
    notes : list of str
    """
    if pairs is None:
        pairs = list(combinations(cells.cells, 2))
    for a, b in pairs:
        for c in (a, b):
            if c not in cells.cells:
                raise AnalysisError(f"`pairs`: no cell {c!r}; cells: {', '.join(cells.cells)}")
    if len(pairs) == 0:
        raise AnalysisError("post-hoc tests need at least 2 cells")
    notes = []
    if missing == "listwise":
        used = list(dict.fromkeys(c for pair in pairs for c in pair))
        wide, dropped = complete_wide(cells, subject, used, why="listwise, as in the ANOVA")
        notes += dropped
    else:
        wide = cells.long.pivot_table(index=subject, columns=CELL, values=VALUE, aggfunc="first")
    rows = []
    for a, b in pairs:
        both = wide[[a, b]].dropna()
        r = paired_t_row(both[b].to_numpy(), both[a].to_numpy(), level)
        rows.append(
            {
                "contrast": f"{a} - {b}",
                "A": a,
                "B": b,
                "n": r["n"],
                "M_A": float(both[a].mean()),
                "M_B": float(both[b].mean()),
                **{k: v for k, v in r.items() if k != "n"},
            }
        )
    table = pd.DataFrame(rows).rename(columns={"p": "p_unc"})
    ok = table["p_unc"].notna()
    table["p_corr"] = float("nan")
    if ok.any():
        table.loc[ok, "p_corr"] = multipletests(table.loc[ok, "p_unc"], method=correction)[1]
    table["significant"] = table["p_corr"] < alpha
    cols = [
        "contrast",
        "A",
        "B",
        "n",
        "M_A",
        "M_B",
        "M_diff",
        "SD_diff",
        "CI_low",
        "CI_high",
        "t",
        "df",
        "p_unc",
        "p_corr",
        "d_z",
        "significant",
    ]
    table = table[cols]
    name = {"holm": "p_holm", "bonferroni": "p_bonf"}[correction]
    dec = est_decimals(table["M_A"], table["M_B"], table["M_diff"])
    apa = [
        f"{r['contrast']}: {t_phrase(r, level, r['p_corr'], name, dec)}"
        for r in table.to_dict(orient="records")
    ]
    label = {"holm": "Holm", "bonferroni": "Bonferroni"}[correction]
    notes.append(
        f"{label} correction over {len(pairs)} comparison(s); confidence intervals uncorrected."
    )
    if missing == "pairwise" and table["n"].nunique() > 1:
        notes.append(
            f"Pairwise deletion: n = {table['n'].min()} to {table['n'].max()} per comparison."
        )
    return table, apa, notes
