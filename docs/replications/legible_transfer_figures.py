"""Per-update numbers and the figure of the task-generalisation section of legible.md (5.3).

Usage::

    .venv/bin/python docs/replications/legible_transfer_figures.py TRANSFER_RUN [TRAIN_RUN]

Prints, per condition of the test run (``trained``, ``untrained``), the mean of ``planner.V``
and ``planner.V_pred`` per PIBBO update (habituation left out) with 95 % t intervals across
participants, and the percent changes first -> last and first -> second update; for the
training run the same first -> last changes per case. Writes
``docs/replications/img/legible_transfer_cost.png`` (the paper's Figure 9: both groups' costs
over the updates with CI bands).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from legible_figures import IMG, per_update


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


if __name__ == "__main__":
    main(sys.argv[1:])
