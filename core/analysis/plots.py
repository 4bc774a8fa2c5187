"""PNG plots of analyses: box plots per cell, metric over trials, time series per cell.

matplotlib is the optional extra ``plots``; it is imported here only, lazily, and drawn with the
Agg canvas directly (no pyplot, so no global backend switch and no windows).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from .band import LoadSeries, episode_series
from .result import AnalysisError, AnalysisResult
from .run import _coerce
from .table import CELL, VALUE, cell_values, prepare

__all__ = ["plots"]


def _figure(width: float = 6.4, height: float = 4.2):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")[:60] or "analysis"


def _mean_ci(block: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and t-based CI over the rows of ``block`` (participants x points), NaN-aware."""
    n = np.sum(~np.isnan(block), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = np.nanmean(block, axis=0)
        sd = np.nanstd(block, axis=0, ddof=1)
        half = stats.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(n)
    half = np.where(n > 1, half, np.nan)
    return m, m - half, m + half


def _box(spec, table: pd.DataFrame, path: Path) -> Path:
    rows, _ = prepare(spec, table, metric=spec.metric)
    cells = cell_values(rows, spec.metric, spec.factors, spec.subject, spec.aggregate)
    wide = cells.long.pivot_table(index=spec.subject, columns=CELL, values=VALUE, aggfunc="first")
    wide = wide.reindex(columns=cells.cells)
    fig, ax = _figure(max(4.0, 1.2 * len(cells.cells) + 2), 4.2)
    positions = np.arange(1, len(cells.cells) + 1)
    for _, values in wide.iterrows():
        ax.plot(
            positions,
            values.to_numpy(float),
            color="0.55",
            alpha=0.45,
            lw=0.8,
            marker="o",
            ms=3,
            zorder=1,
        )
    data = [wide[c].dropna().to_numpy(float) for c in cells.cells]
    ax.boxplot(
        data,
        positions=positions,
        widths=0.5,
        showfliers=False,
        zorder=2,
        medianprops={"color": "C1", "lw": 2},
        patch_artist=True,
        boxprops={"facecolor": "none"},
    )
    ax.set_xticks(positions, cells.cells, rotation=20 if len(cells.cells) > 4 else 0)
    ax.set_xlabel(" x ".join(spec.factors))
    ax.set_ylabel(spec.metric)
    ax.set_title(spec.label(), fontsize=10)
    fig.savefig(path)
    return path


def _trials(spec, table: pd.DataFrame, path: Path) -> Path | None:
    rows, _ = prepare(spec, table, metric=spec.metric)
    if "trial" not in rows.columns or rows["trial"].nunique() < 2:
        return None
    fig, ax = _figure()
    cells = cell_values(rows, spec.metric, spec.factors, spec.subject, "mean")
    trials = sorted(rows["trial"].unique())
    for k, cell in enumerate(cells.cells):
        levels = cell.split("/") if len(spec.factors) > 1 else [cell]
        mask = np.ones(len(rows), dtype=bool)
        for f, level in zip(spec.factors, levels, strict=True):
            mask &= rows[f].astype(str).to_numpy() == level
        part = rows[mask]
        block = part.pivot_table(
            index=spec.subject, columns="trial", values=spec.metric, aggfunc="mean"
        ).reindex(columns=trials)
        m, lo, hi = _mean_ci(block.to_numpy(float), spec.ci)
        ax.plot(trials, m, color=f"C{k % 10}", marker="o", ms=3, label=cell)
        ax.fill_between(trials, lo, hi, color=f"C{k % 10}", alpha=0.2, lw=0)
    for block in getattr(spec, "blocks", None) or []:
        n = max(trials) + 1
        idx = [i if i >= 0 else n + i for i in block]
        ax.axvspan(min(idx) - 0.4, max(idx) + 0.4, color="0.85", zorder=0)
    ax.set_xlabel("trial")
    ax.set_ylabel(spec.metric)
    ax.set_title(f"{spec.label()} (mean, {spec.ci * 100:g}% CI)", fontsize=10)
    ax.legend(fontsize=8, frameon=False)
    fig.savefig(path)
    return path


def _series(spec, table: pd.DataFrame, path: Path, load_series: LoadSeries | None) -> Path:
    if load_series is None:
        raise AnalysisError("time-series plot needs a series loader")
    rows, _ = prepare(spec, table, metric=None)
    rows = rows[rows["series_file"].fillna("").astype(str) != ""]
    cells = cell_values(rows.assign(_one=1.0), "_one", spec.factors, spec.subject, "mean")
    fig, ax = _figure()
    for k, cell in enumerate(cells.cells):
        levels = cell.split("/") if len(spec.factors) > 1 else [cell]
        mask = np.ones(len(rows), dtype=bool)
        for f, level in zip(spec.factors, levels, strict=True):
            mask &= rows[f].astype(str).to_numpy() == level
        episodes = []
        for subject, file in zip(
            rows.loc[mask, spec.subject], rows.loc[mask, "series_file"], strict=True
        ):
            v, t = episode_series(spec, load_series(file), file)
            episodes.append((subject, np.arange(v.size, dtype=float) if t is None else t, v))
        if not episodes:
            continue
        t0 = max(e[1][0] for e in episodes)
        t1 = min(e[1][-1] for e in episodes)
        dt = float(np.median(np.diff(episodes[0][1]))) if episodes[0][1].size > 1 else 1.0
        grid = np.arange(t0, t1 + dt / 2, dt)
        per_subject: dict[Any, list[np.ndarray]] = {}
        for subject, t, v in episodes:
            per_subject.setdefault(subject, []).append(np.interp(grid, t, v))
        block = np.array([np.mean(vs, axis=0) for vs in per_subject.values()])
        m, lo, hi = _mean_ci(block, spec.ci)
        ax.plot(grid, m, color=f"C{k % 10}", lw=1.2, label=cell)
        ax.fill_between(grid, lo, hi, color=f"C{k % 10}", alpha=0.2, lw=0)
    ax.axhspan(*spec.band, color="C2", alpha=0.12, zorder=0, label="band")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(spec.series)
    ax.set_title(f"{spec.label()} (mean, {spec.ci * 100:g}% CI)", fontsize=10)
    ax.legend(fontsize=8, frameon=False)
    fig.savefig(path)
    return path


def plots(
    results_or_specs: Sequence[AnalysisResult | Any],
    table: pd.DataFrame,
    out_dir: str | Path,
    load_series: LoadSeries | None = None,
) -> list[Path]:
    """Draw the plots of the given analyses into ``out_dir`` as PNG files.

    Per metric analysis: a box plot per cell with each participant's points joined, and (with
    more than one trial) the metric over trials per cell with a CI band. Per
    ``fraction_in_band``: the series over time per cell with a CI band and the band shaded.
    Identical plots of several analyses are drawn once. A plot that cannot be drawn is skipped
    with a warning.

    Parameters
    ----------
    results_or_specs : sequence of AnalysisResult or AnalysisSpec (or mapping)
        What to plot.
    table : pandas.DataFrame
        The tidy results table.
    out_dir : str or Path
        Folder for the PNG files (created if needed).
    load_series : callable, optional
        Series loader, needed for time-series plots.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    seen: set[tuple] = set()
    for i, item in enumerate(results_or_specs):
        spec = item.spec if isinstance(item, AnalysisResult) else item
        try:
            spec = _coerce(spec) if isinstance(spec, Mapping) else spec
        except Exception as exc:
            warnings.warn(f"plot {i}: invalid analysis ({exc})", stacklevel=2)
            continue
        stem = f"{i:02d}_{_slug(spec.label())}"
        common = (tuple(spec.factors), repr(spec.where), repr(spec.trials), spec.subject)
        jobs = []
        if spec.type == "fraction_in_band":
            key = ("series", spec.series, spec.band, spec.component, spec.window, *common)
            jobs.append((key, lambda p, s=spec: _series(s, table, p, load_series), "series"))
        else:
            key = ("box", spec.metric, spec.aggregate, *common)
            jobs.append((key, lambda p, s=spec: _box(s, table, p), "box"))
            key = ("trials", spec.metric, repr(getattr(spec, "blocks", None)), *common)
            jobs.append((key, lambda p, s=spec: _trials(s, table, p), "trials"))
        for key, draw, suffix in jobs:
            if key in seen:
                continue
            seen.add(key)
            try:
                path = draw(out / f"{stem}_{suffix}.png")
            except Exception as exc:
                warnings.warn(f"plot {stem}_{suffix}: skipped ({exc})", stacklevel=2)
                continue
            if path is not None:
                written.append(path)
    return written
