"""Fraction of time a time series stays inside a band [lo, hi], per condition.

Per episode: the fraction of (non-missing) samples with lo <= value <= hi, above hi and below
lo. Samples are uniform in simulator time, so a fraction of samples is a fraction of time.
Episodes are collapsed per participant x cell with the spec's ``aggregate``; the cell
statistics are across participants.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pandas as pd

from .descriptive import describe_cells
from .result import AnalysisError
from .table import cell_values

__all__ = ["LoadSeries", "band_fractions", "episode_series", "fraction_in_band_table"]

LoadSeries = Callable[[str], Mapping[str, np.ndarray]]


def episode_series(
    spec, data: Mapping[str, np.ndarray], where: str
) -> tuple[np.ndarray, np.ndarray | None]:
    """The spec's series of one episode as a 1-D array (and its time vector, if any).

    Applies ``component`` and ``window``; raises :class:`AnalysisError` naming the episode when
    the series is missing or has the wrong shape.
    """
    if spec.series not in data:
        keys = ", ".join(k for k in data if k != "t")
        raise AnalysisError(f"episode {where}: no series {spec.series!r}; series: {keys}")
    v = np.asarray(data[spec.series], dtype=float)
    t = np.asarray(data["t"], dtype=float) if "t" in data else None
    if v.ndim > 1:
        flat = v.reshape(v.shape[0], -1)
        if spec.component == "norm":
            v = np.linalg.norm(flat, axis=1)
        elif isinstance(spec.component, int):
            if not 0 <= spec.component < flat.shape[1]:
                raise AnalysisError(
                    f"episode {where}: component {spec.component} out of range for series "
                    f"{spec.series!r} of shape {v.shape}"
                )
            v = flat[:, spec.component]
        else:
            raise AnalysisError(
                f"series {spec.series!r} has shape {v.shape}; set `component` to a column "
                "index or 'norm'"
            )
    if spec.window is not None:
        if t is None:
            raise AnalysisError(f"episode {where}: `window` needs the time vector 't'")
        keep = (t >= spec.window[0]) & (t <= spec.window[1])
        v, t = v[keep], t[keep]
    return v, t


def band_fractions(v: np.ndarray, lo: float, hi: float) -> tuple[float, float, float]:
    """Fractions of the non-missing samples inside [lo, hi], above hi and below lo."""
    v = v[~np.isnan(v)]
    if v.size == 0:
        return np.nan, np.nan, np.nan
    return (
        float(np.mean((v >= lo) & (v <= hi))),
        float(np.mean(v > hi)),
        float(np.mean(v < lo)),
    )


def fraction_in_band_table(
    spec, rows: pd.DataFrame, load_series: LoadSeries | None
) -> tuple[dict[str, pd.DataFrame], list[str], list[str]]:
    """Per-cell M/SD/CI of the fraction of time in the band (and above, below).

    Returns
    -------
    tables : dict
        ``band``: ``cell``, ``n``, ``M_in``, ``SD_in``, ``CI_low``, ``CI_high``, ``M_above``,
        ``M_below``.
    apa : list of str
    notes : list of str
    """
    if load_series is None:
        raise AnalysisError(
            "fraction_in_band needs the episodes' time series, but no series loader was given"
        )
    if "series_file" not in rows.columns:
        raise AnalysisError("fraction_in_band needs a 'series_file' column")
    notes = []
    files = rows["series_file"].fillna("").astype(str)
    without = files == ""
    if without.all():
        raise AnalysisError("no episode has a series file")
    if without.any():
        notes.append(f"{int(without.sum())} episode(s) without a series file left out.")
    rows = rows[~without].copy()
    lo, hi = spec.band
    fractions = []
    for path in rows["series_file"]:
        try:
            data = load_series(path)
        except AnalysisError:
            raise
        except Exception as exc:
            raise AnalysisError(f"cannot load series file {path!r}: {exc}") from exc
        v, _ = episode_series(spec, data, path)
        fractions.append(band_fractions(v, lo, hi))
    rows[["_in", "_above", "_below"]] = np.array(fractions, dtype=float).reshape(-1, 3)
    described = {}
    for column in ("_in", "_above", "_below"):
        cells = cell_values(rows, column, spec.factors, spec.subject, spec.aggregate)
        described[column] = describe_cells(cells, spec.ci).set_index("cell")
        if column == "_in":
            notes += [n.replace("'_in'", "the fraction in band") for n in cells.notes]
    d = described["_in"]
    table = pd.DataFrame(
        {
            "cell": d.index,
            "n": d["n"].to_numpy(),
            "M_in": d["M"].to_numpy(),
            "SD_in": d["SD"].to_numpy(),
            "CI_low": d["CI_low"].to_numpy(),
            "CI_high": d["CI_high"].to_numpy(),
            "M_above": described["_above"]["M"].reindex(d.index).to_numpy(),
            "M_below": described["_below"]["M"].reindex(d.index).to_numpy(),
        }
    )
    pct = f"{spec.ci * 100:g}%"
    apa = [
        f"{r.cell}: {100 * r.M_in:.1f} % of time in [{lo:g}, {hi:g}] (SD = {100 * r.SD_in:.1f} %, "
        f"{pct} CI [{100 * r.CI_low:.1f}, {100 * r.CI_high:.1f}] %), "
        f"above {100 * r.M_above:.1f} %, below {100 * r.M_below:.1f} %, n = {r.n}"
        for r in table.itertuples()
    ]
    return {"band": table}, apa, notes
