"""Figures and per-update numbers of docs/replications/legible.md from run folders.

Usage::

    .venv/bin/python docs/replications/legible_figures.py ADAPT_RUN [ABBA_RUN]

Prints, per run and condition, the mean of ``planner.V`` and ``planner.V_pred`` per PIBBO
update with a 95 % t interval across participants, the percent change first -> last update,
for a run with both robots the paired t-test adaptive vs non-adaptive per update,
and for the adaptive sessions the signed lateral deviation of each goal's converged DMP path
at mid path (from the exported weights, ``sessions/KEY/planner.npz``): the horizontal offset
from the straight start-goal line, perpendicular to it, positive to the left of the direction
of travel seen from above (``z x d``; for these paths toward the human the -y side, the
human's right), at the sample where the progress along the line reaches one half. Writes
``docs/replications/img/legible_cost.png`` (cost over updates with CI bands) and
``legible_paths.png`` (the converged paths of the three goals, top view, mean over
participants).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from hristudy.core.results import RunFolder
from hristudy.plugins.dmp.dmp import DMP

IMG = Path(__file__).resolve().parent / "img"


def per_update(table: pd.DataFrame, column: str) -> pd.DataFrame:
    """Mean and 95 % CI across participants of ``column`` per (condition, update)."""
    t = table[pd.to_numeric(table["planner.habituation"]) == 0].copy()
    t["update"] = pd.to_numeric(t["planner.pibbo_update"]).astype(int) + 1
    t[column] = pd.to_numeric(t[column])
    per = t.groupby(["condition", "update", "participant"])[column].mean().reset_index()
    rows = []
    for (cond, upd), g in per.groupby(["condition", "update"]):
        x = g[column].to_numpy()
        half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
        rows.append({"condition": cond, "update": upd, "M": x.mean(), "half": half, "n": len(x)})
    return pd.DataFrame(rows)


def lateral_deviation(start: np.ndarray, goal: np.ndarray, path: np.ndarray) -> float:
    """Signed horizontal offset from the start-goal line at half progress (module docstring)."""
    d = goal - start
    progress = (path - start) @ d / (d @ d)
    k = int(np.flatnonzero(progress >= 0.5)[0])
    side = np.array([-d[1], d[0], 0.0])
    side /= np.linalg.norm(side)
    return float((path[k] - start) @ side)


def converged_paths(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paths (sessions, goals, T, 3) of the adaptive sessions' exported weights."""
    dmp = DMP()
    paths, start, goals = [], None, None
    for entry in RunFolder(run).load_exports("planner"):
        if entry["condition"] != "adaptive":
            continue
        a = entry["arrays"]
        start, goals = a["start"], a["goals"]
        paths.append([dmp.rollout(a["weights"][g], start, goals[g]).y for g in range(len(goals))])
    return np.array(paths), start, goals


def paired_per_update(table: pd.DataFrame, column: str, first: str, second: str) -> None:
    """Print, per update, the paired t-test of ``column`` between two conditions."""
    t = table[pd.to_numeric(table["planner.habituation"]) == 0].copy()
    t["update"] = pd.to_numeric(t["planner.pibbo_update"]).astype(int) + 1
    t[column] = pd.to_numeric(t[column])
    means = t.groupby(["update", "participant", "condition"])[column].mean().unstack()
    for update, m in means.groupby(level="update"):
        diff = m[second] - m[first]
        res = stats.ttest_rel(m[second], m[first])
        print(
            f"{column} update {update}: {second} - {first} M_diff = {diff.mean():+.2f}, "
            f"t({len(diff) - 1}) = {res.statistic:.2f}, p = {res.pvalue:.4f}"
        )


def main(runs: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    IMG.mkdir(exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for run in runs:
        table = pd.read_csv(Path(run) / "episodes.csv", keep_default_na=False)
        print(f"== {run}")
        for column, ax in zip(("planner.V", "planner.V_pred"), axes, strict=True):
            pu = per_update(table, column)
            for cond, g in pu.groupby("condition"):
                first, last = g.M.iloc[0], g.M.iloc[-1]
                print(f"{column:15s} {cond:13s} " + " ".join(f"{m:6.2f}" for m in g.M))
                print(
                    f"{'':15s} {'':13s} first -> last update: {100 * (last - first) / first:+.1f} %"
                )
                label = f"{Path(run).name}: {cond}"
                ax.plot(g["update"], g.M, marker="o", label=label)
                ax.fill_between(g["update"], g.M - g.half, g.M + g.half, alpha=0.2)
            if {"adaptive", "non-adaptive"} <= set(table["condition"]):
                paired_per_update(table, column, "non-adaptive", "adaptive")
            ax.set_xlabel("PIBBO update")
            ax.set_ylabel(column.split(".")[1])
        paths, start, goals = converged_paths(Path(run))
        if len(paths):
            dev = np.array(
                [
                    [lateral_deviation(start, goals[g], p[g]) for g in range(len(goals))]
                    for p in paths
                ]
            )
            for g in range(len(goals)):
                x = dev[:, g]
                print(
                    f"goal {g}: lateral deviation at mid path M = {100 * x.mean():+.1f} cm, "
                    f"SD = {100 * x.std(ddof=1):.1f} cm, n = {len(x)}"
                )
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(IMG / "legible_cost.png", dpi=120)
    paths, start, goals = converged_paths(Path(runs[0]))
    if len(paths):
        fig, ax = plt.subplots(figsize=(5, 4))
        for g in range(len(goals)):
            mean = paths[:, g].mean(axis=0)
            ax.plot(mean[:, 1], mean[:, 0], label=f"goal {g}")
            ax.plot([start[1], goals[g][1]], [start[0], goals[g][0]], "k:", lw=0.8)
        ax.plot(goals[:, 1], goals[:, 0], "ks")
        ax.set_xlabel("y (m)")
        ax.set_ylabel("x (m)")
        ax.set_title("Converged paths (mean); dotted: straight", fontsize=10)
        ax.legend()
        fig.tight_layout()
        fig.savefig(IMG / "legible_paths.png", dpi=120)


if __name__ == "__main__":
    main(sys.argv[1:])
