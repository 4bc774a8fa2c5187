"""Sweep of the yield layer's risk on the closed-loop test's walks (how ``yield_risk`` was chosen).

The walks of ``tests/plugins/test_accompany_closed_loop.py`` (the field, sensor-noise seeds
``0..N-1``, walking speed 1.5 m/s, fix variance 2 m^2) with an estimator + IMM prediction +
``mpc`` (any planner parameters as JSON). Prints per walk the human contacts, the fraction of
the time after 10 s with the distance error (distance - 2 m) in [0, 1] m, the closest pass
(m), the yield interventions and brakes, the estimate's median position std along the
robot-human direction, and the totals. These seeds are the tuning set; evaluate on
``studies/accompany_safety.toml`` (other walks).

Run: ``.venv/bin/python bench/bench_yield_risk.py [--estimator imm-ukf|imm] [--seeds 20]
[--planner '{"preset": "safe", "yield_risk": 0.001}']``
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Participant
from hristudy.plugins.estimators import IMMEstimator, IMMUKFEstimator
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc import MPCPlanner
from hristudy.plugins.predictors import IMMPredictor

SCHEDULE = Schedule(sensor_rate=20.0, control_rate=2.0, max_time=200.0)
ESTIMATORS = {"imm-ukf": IMMUKFEstimator, "imm": IMMEstimator}


def walk(estimator: str, planner: dict, seed: int):
    """One walk of the closed-loop test (same streams, same participant)."""
    streams = EpisodeStreams(*(np.random.default_rng([seed, i]) for i in range(6)))
    participant = Participant(0, {"walking_speed": 1.5, "fix_noise_var": 2.0})
    return run_episode(
        FieldSimulator(), ESTIMATORS[estimator](), IMMPredictor(), MPCPlanner(**planner),
        SCHEDULE, participant, streams,
    )  # fmt: skip


def summary(rec) -> dict[str, float]:
    """Contacts, time in band, closest pass, interventions and estimate std of one walk."""
    c = (np.asarray(rec.extra["contact_human"]) > 0).astype(int)
    d = np.linalg.norm(rec.robot[:, :2] - rec.human[:, :2], axis=1)
    late = rec.t >= 10.0
    err = d[late] - 2.0
    info = rec.action_info
    # estimate std along the robot-human direction at the estimate times
    idx = np.searchsorted(rec.t, rec.est_t).clip(0, len(rec.t) - 1)
    labels = list(rec.est_labels)
    ix, iy = labels.index("x"), labels.index("y")
    n = rec.human[idx, :2] - rec.robot[idx, :2]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    S = rec.est_cov[:, [ix, iy]][:, :, [ix, iy]]
    sigma_n = np.sqrt(np.einsum("ki,kij,kj->k", n, S, n))
    return {
        "contacts": float(np.sum(np.diff(np.r_[0, c]) == 1)),
        "band": float(np.mean((err >= 0.0) & (err <= 1.0))),
        "closest": float(d.min()),
        "yield": float(np.nansum(info.get("yield", [0.0]))),
        "yield_brake": float(np.nansum(info.get("yield_brake", [0.0]))),
        "sigma_n": float(np.median(sigma_n)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--estimator", default="imm-ukf", choices=sorted(ESTIMATORS))
    ap.add_argument("--seeds", type=int, default=20, help="walks: seeds 0..N-1")
    ap.add_argument("--planner", default='{"preset": "safe"}', help="mpc parameters (JSON)")
    args = ap.parse_args()
    planner = json.loads(args.planner)
    rows = []
    for seed in range(args.seeds):
        s = summary(walk(args.estimator, planner, seed))
        rows.append(s)
        print(f"seed {seed:2d}: " + ", ".join(f"{k} {v:.3g}" for k, v in s.items()), flush=True)
    walks = sum(r["contacts"] > 0 for r in rows)
    print(
        f"{args.estimator} + mpc {planner}: walks with a human contact {walks} of {len(rows)}, "
        f"time in band {np.mean([r['band'] for r in rows]):.1%}, closest pass "
        f"{min(r['closest'] for r in rows):.2f} m, yield steps per walk "
        f"{np.mean([r['yield'] for r in rows]):.0f}, brakes "
        f"{np.mean([r['yield_brake'] for r in rows]):.1f}, median estimate std along the "
        f"robot-human direction {np.median([r['sigma_n'] for r in rows]):.2f} m"
    )


if __name__ == "__main__":
    main()
