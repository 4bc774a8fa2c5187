"""Per-update numbers and the figure of the task-generalisation section of legible.md (5.3).

Usage::

    .venv/bin/python docs/replications/legible_transfer_figures.py TRANSFER_RUN [TRAIN_RUN]

Prints, per condition of the test run (``trained``, ``untrained``), the mean of ``planner.V``
and ``planner.V_pred`` per PIBBO update (habituation left out) with 95 % t intervals across
participants, and the percent changes first -> last and first -> second update; for the
training run the same changes per case, and how well the shipped regression
(``studies/legible_transfer_regression.npz``) fits the training run's exported weights (R^2
over all goal policies and weights, and the largest change of a weight between the two
mountings, 180 x its mounting coefficient). Writes
``docs/replications/img/legible_transfer_cost.png`` (the paper's Figure 9: both groups' costs
over the updates with CI bands).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from legible_figures import IMG, per_update

from hristudy.core.results import RunFolder
from hristudy.plugins.dmp.regression import WeightRegression, configuration_features

REGRESSION = Path(__file__).resolve().parents[2] / "studies" / "legible_transfer_regression.npz"


def _print(table: pd.DataFrame, column: str) -> pd.DataFrame:
    pu = per_update(table, column)
    for cond, g in pu.groupby("condition"):
        m = g.M.to_numpy()
        print(f"{column:15s} {cond:11s} " + " ".join(f"{v:6.2f}" for v in m))
        if len(m) > 1:
            print(
                f"{'':15s} {'':11s} first -> second {100 * (m[1] - m[0]) / m[0]:+.1f} %, "
                f"first -> last {100 * (m[-1] - m[0]) / m[0]:+.1f} %, "
                "95 % CI half-widths " + " ".join(f"{h:.2f}" for h in g.half)
            )
    return pu


def main(runs: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = pd.read_csv(Path(runs[0]) / "episodes.csv", keep_default_na=False)
    print(f"== {runs[0]}")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for column, ax in zip(("planner.V", "planner.V_pred"), axes, strict=True):
        pu = _print(table, column)
        for cond, g in pu.groupby("condition"):
            ax.plot(g["update"], g.M, marker="o", label=cond)
            ax.fill_between(g["update"], g.M - g.half, g.M + g.half, alpha=0.2)
        ax.set_xlabel("PIBBO update")
        ax.set_ylabel(column.split(".")[1])
    axes[0].legend(fontsize=8)
    axes[0].set_title("Configuration D, robot on the human's side", fontsize=9)
    fig.tight_layout()
    IMG.mkdir(exist_ok=True)
    fig.savefig(IMG / "legible_transfer_cost.png", dpi=120)
    for run in runs[1:]:
        print(f"== {run}")
        train = pd.read_csv(Path(run) / "episodes.csv", keep_default_na=False)
        for column in ("planner.V", "planner.V_pred"):
            _print(train, column)
        reg = WeightRegression.load(REGRESSION)
        exports = RunFolder(run).load_exports("planner")
        X = np.concatenate(
            [
                configuration_features(
                    e["arrays"]["goal_plane"], float(e["arrays"]["mounting_deg"])
                )
                for e in exports
            ]
        )
        Y = np.concatenate([e["arrays"]["weights"] for e in exports]).reshape(len(X), -1)
        fit = reg.predict(X).reshape(len(X), -1)
        r2 = 1 - ((Y - fit) ** 2).sum() / ((Y - Y.mean(axis=0)) ** 2).sum()
        print(
            f"regression: {len(X)} goal policies, rank {reg.rank}, R^2 = {r2:.3f}, largest "
            f"|weight| {np.abs(Y).max():.1f}, largest mounting effect "
            f"{180 * np.abs(reg.coef[-1]).max():.1f}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
