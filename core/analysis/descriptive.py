"""Descriptive statistics per cell: M, SD, SE, n and a t-based confidence interval."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .fmt import est_decimals, fmt_ci, fmt_est
from .table import CELL, VALUE, Cells, ci_mean

__all__ = ["describe_cells", "descriptives_apa"]


def describe_cells(cells: Cells, level: float) -> pd.DataFrame:
    """One row per cell with n, M, SD, SE, CI_low, CI_high across participants.

    Parameters
    ----------
    cells : Cells
        One value per participant x cell.
    level : float
        Confidence level of the interval (e.g. 0.95).

    Returns
    -------
    pandas.DataFrame
        Columns ``cell``, ``n``, ``M``, ``SD``, ``SE``, ``CI_low``, ``CI_high``.
    """
    rows = []
    for cell in cells.cells:
        x = cells.long.loc[cells.long[CELL] == cell, VALUE].to_numpy(float)
        m, sd, lo, hi, n = ci_mean(x, level)
        rows.append(
            {
                "cell": cell,
                "n": n,
                "M": m,
                "SD": sd,
                "SE": sd / np.sqrt(n) if n else np.nan,
                "CI_low": lo,
                "CI_high": hi,
            }
        )
    return pd.DataFrame(rows)


def descriptives_apa(table: pd.DataFrame, level: float) -> list[str]:
    """``cell: M = 0.31, SD = 0.05, 95% CI [0.29, 0.33], n = 20`` per row."""
    pct = f"{level * 100:g}%"
    dec = est_decimals(table["M"], table["SD"])
    return [
        f"{r.cell}: M = {fmt_est(r.M, dec)}, SD = {fmt_est(r.SD, dec)}, {pct} CI "
        f"{fmt_ci(r.CI_low, r.CI_high, dec)}, n = {r.n}"
        for r in table.itertuples()
    ]


def unequal_n_note(table: pd.DataFrame) -> list[str]:
    """A note when cells have different numbers of participants."""
    if table["n"].nunique() > 1:
        return [
            f"Unequal n across cells (failed, excluded or missing sessions): "
            f"n = {table['n'].min()} to {table['n'].max()}; each cell uses all its participants."
        ]
    return []
