"""Per-condition contact and distance tables of docs/replications/accompany.md from a run folder.

Usage::

    .venv/bin/python docs/replications/accompany_tables.py RUN [FIRST SECOND]

Prints, per condition of the run's ``episodes.csv`` (one walk per participant and condition),
a markdown table: walks with a human contact, contacts per walk, % of time with the distance
error in the band (``dist_err_pct_band``), mean and smallest minimum human-robot distance,
yield steps and brakes per walk (MPC preset ``safe``; mean and SD), recovery plans (fraction
of steps) and QP retries per walk; and, where the run has the columns, position RMSE
overall and at turns (eq. 7), prediction error overall and at turns (eq. 8), the mean speed
difference (eq. 10b) and the share of MPC steps on the brake fallback. With two condition
names, also the paired t-test of the
minimum distance ``SECOND - FIRST`` over participants (scipy).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats


def _mean_sd(x: pd.Series) -> str:
    return "-" if x.isna().all() else f"{x.mean():.1f} (SD {x.std(ddof=1):.1f})"


def condition_table(table: pd.DataFrame) -> pd.DataFrame:
    """The per-condition rows (module docstring), conditions as columns in file order."""
    num = table.apply(pd.to_numeric, errors="coerce")
    num["condition"] = table["condition"]
    rows = {}
    for cond, g in num.groupby("condition", sort=False):
        yields = g.get("planner_yield_count", pd.Series(np.nan, index=g.index))
        brakes = g.get("planner_yield_brake_count", pd.Series(np.nan, index=g.index))
        rows[cond] = {
            f"walks with a human contact (of {len(g)})": int((g.human_contact_count > 0).sum()),
            "contacts per walk": f"{g.human_contact_count.mean():.2f}",
            "% time in band": f"{g.dist_err_pct_band.mean():.1f}",
            "mean minimum distance (m)": f"{g.min_distance.mean():.2f}",
            "smallest minimum distance (m)": f"{g.min_distance.min():.2f}",
            "yield steps per walk": _mean_sd(yields),
            "yield brakes per walk": _mean_sd(brakes),
            "recovery plans (fraction of steps)": f"{g.planner_recovery_fraction.mean():.3f}",
            "QP retries per walk": f"{g.planner_qp_retries_count.mean():.2f}",
        }
        for column, name, fmt in _EXTRA_ROWS:
            if column in g:
                rows[cond][name] = fmt.format(g[column].mean())
    return pd.DataFrame(rows)


_EXTRA_ROWS = (  # (column, row name, format of the mean)
    ("est_pos_rmse", "position RMSE (m)", "{:.3f}"),
    ("est_pos_rmse_turning", "position RMSE at turns (m)", "{:.3f}"),
    ("pred_error_mean", "prediction error, mean (m)", "{:.3f}"),
    ("pred_error_turning", "prediction error at turns (m)", "{:.3f}"),
    ("speed_diff_mean", "mean speed difference (m/s)", "{:.3f}"),
    ("planner_fallback_fraction", "MPC steps on the brake fallback (fraction)", "{:.3f}"),
)


def paired_min_distance(table: pd.DataFrame, first: str, second: str) -> str:
    """Paired t-test of ``min_distance`` (second - first) over participants."""
    wide = table.pivot(index="participant", columns="condition", values="min_distance")
    wide = wide.apply(pd.to_numeric)
    d = wide[second] - wide[first]
    res = stats.ttest_rel(wide[second], wide[first])
    lo, hi = stats.t.interval(0.95, len(d) - 1, d.mean(), stats.sem(d))
    return (
        f"min_distance {second} - {first}: M_diff = {d.mean():+.2f} [{lo:.2f}, {hi:.2f}], "
        f"t({len(d) - 1}) = {res.statistic:.2f}, p = {res.pvalue:.2g}"
    )


def main(args: list[str]) -> None:
    table = pd.read_csv(Path(args[0]) / "episodes.csv", keep_default_na=False)
    rows = condition_table(table)
    print("| | " + " | ".join(rows.columns) + " |")
    print("|---" * (len(rows.columns) + 1) + "|")
    for name, row in rows.iterrows():
        print(f"| {name} | " + " | ".join(str(v) for v in row) + " |")
    if len(args) == 3:
        print(paired_min_distance(table, args[1], args[2]))


if __name__ == "__main__":
    main(sys.argv[1:])
