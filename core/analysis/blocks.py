"""Two paired samples (two cells, or two trial blocks per cell) and the percent change between them.

Pairs are complete per comparison: a participant counts when both sides have a value; the notes
say how many did not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .fmt import est_decimals, fmt_est
from .result import AnalysisError
from .table import CELL, VALUE, cell_values, ci_mean, trial_mask

__all__ = ["Pair", "paired_samples", "percent_change_table"]


@dataclass
class Pair:
    """Per-participant values of one comparison (second minus first).

    Attributes
    ----------
    label : str
        Row name: ``"b - a"`` for two levels, the cell for trial blocks.
    first, second : str
        What each side is (a level, or ``trials [0, 1]``).
    x, y : numpy.ndarray
        First and second values, aligned by participant.
    subjects : numpy.ndarray
        The participants, in the same order.
    """

    label: str
    first: str
    second: str
    x: np.ndarray
    y: np.ndarray
    subjects: np.ndarray
    notes: list[str] = field(default_factory=list)


def _pair(label: str, first: str, second: str, a: pd.Series, b: pd.Series) -> Pair:
    both = pd.concat([a.rename("x"), b.rename("y")], axis=1)
    incomplete = both.index[both.isna().any(axis=1)]
    both = both.dropna()
    notes = []
    if len(incomplete):
        ids = ", ".join(map(str, incomplete[:10])) + (", ..." if len(incomplete) > 10 else "")
        notes.append(
            f"{label}: {len(incomplete)} participant(s) without both values left out: {ids}."
        )
    return Pair(
        label,
        first,
        second,
        both["x"].to_numpy(float),
        both["y"].to_numpy(float),
        both.index.to_numpy(),
        notes,
    )


def _by_subject(long: pd.DataFrame, subject: str, cell: str) -> pd.Series:
    part = long[long[CELL] == cell]
    return part.set_index(subject)[VALUE]


def paired_samples(spec, rows: pd.DataFrame) -> tuple[list[Pair], list[str]]:
    """The comparisons a ``paired_t``, ``wilcoxon`` or ``percent_change`` spec asks for.

    Parameters
    ----------
    spec : PairedTSpec or WilcoxonSpec or PercentChangeSpec
        With ``levels`` (one comparison of two cells of ``within``) or ``blocks`` (one
        comparison of two trial blocks in every cell of ``within``).
    rows : pandas.DataFrame
        Included rows of the results table.

    Returns
    -------
    pairs : list of Pair
    notes : list of str
    """
    subject, factors = spec.subject, spec.factors
    if spec.levels is not None:
        cells = cell_values(rows, spec.metric, factors, subject, spec.aggregate)
        first, second = spec.levels
        for level in spec.levels:
            if level not in cells.cells:
                raise AnalysisError(
                    f"`levels`: no cell {level!r} of {'/'.join(factors)}; cells: "
                    f"{', '.join(cells.cells)}"
                )
        a = _by_subject(cells.long, subject, first)
        b = _by_subject(cells.long, subject, second)
        return [_pair(f"{second} - {first}", first, second, a, b)], cells.notes
    block_a, block_b = spec.blocks
    if "trial" not in rows.columns:
        raise AnalysisError("`blocks` needs a 'trial' column")
    parts = []
    for block in (block_a, block_b):
        chosen = rows[trial_mask(rows, block, subject)]
        if chosen.empty:
            raise AnalysisError(f"`blocks`: no rows with trial(s) {block}")
        parts.append(cell_values(chosen, spec.metric, factors, subject, spec.aggregate))
    notes = [n for p in parts for n in p.notes]
    pairs = []
    order = parts[0].cells + [c for c in parts[1].cells if c not in parts[0].cells]
    for cell in order:
        a = _by_subject(parts[0].long, subject, cell)
        b = _by_subject(parts[1].long, subject, cell)
        pairs.append(_pair(cell, f"trials {block_a}", f"trials {block_b}", a, b))
    if len(pairs) > 1:
        notes.append(
            f"One comparison per cell of {'/'.join(factors)}; not corrected for multiplicity."
        )
    return pairs, notes


def percent_change_table(pairs: list[Pair], level: float) -> tuple[pd.DataFrame, list[str]]:
    """Percent change from first to second per comparison.

    ``pct_change`` is the change of the means, 100 (M_second - M_first) / M_first; ``M_pct``,
    ``SD_pct`` and the CI describe the participants' own percent changes (participants whose
    first value is 0 have none).
    """
    rows, apa = [], []
    for p in pairs:
        m1 = float(np.mean(p.x)) if p.x.size else np.nan
        m2 = float(np.mean(p.y)) if p.y.size else np.nan
        dec = est_decimals(m1, m2)
        ok = p.x != 0
        own = 100 * (p.y[ok] - p.x[ok]) / p.x[ok]
        m, sd, lo, hi, n_own = ci_mean(own, level)
        if (~ok).any():
            p.notes.append(
                f"{p.label}: {int((~ok).sum())} participant(s) with first value 0 "
                "have no own percent change."
            )
        pct = 100 * (m2 - m1) / m1 if m1 not in (0.0,) and not np.isnan(m1) else np.nan
        rows.append(
            {
                "comparison": p.label,
                "first": p.first,
                "second": p.second,
                "n": int(p.x.size),
                "M_first": m1,
                "M_second": m2,
                "pct_change": pct,
                "M_pct": m,
                "SD_pct": sd,
                "CI_low_pct": lo,
                "CI_high_pct": hi,
            }
        )
        apa.append(
            f"{p.label}: M = {fmt_est(m1, dec)} ({p.first}) -> {fmt_est(m2, dec)} ({p.second}), "
            f"{pct:+.1f} %; participants' own change M = {m:+.1f} %, SD = {sd:.1f} %, "
            f"{level * 100:g}% CI [{lo:+.1f}, {hi:+.1f}] %, n = {n_own}"
        )
    return pd.DataFrame(rows), apa
