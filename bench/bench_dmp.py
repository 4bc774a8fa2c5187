"""Hot paths of the legible-motion core (plugins/dmp) beside their anchors.

1. DMP rollout (406 samples, 3 dimensions): ours, a batch of 15 (one update's samples) and,
   as anchor, scipy's RK45 on the same continuous system.
2. One PIBBO update (15 proposals and commits, 15-dimensional search space).
3. ProMP conditioning on 20 points + a 50-point prediction: ours (joint, with duration
   estimation, and with a fixed duration) beside ``movement_primitives`` point by point.
4. One control step (IK + field + impedance) on the 7-joint test chain, Jacobian given.
5. One whole trial of ``studies/legible_adapt.toml`` (arm-observer world, kf-cv-3d, promp,
   dmp-adaptive, its metrics; through the core's ``run_session``), wall time per trial.
6. With ``--study``: the full 5.2.1 study (``hristudy run studies/legible_adapt.toml``) on 1
   and 2 workers, wall time of each (about 15 x 180 trials: minutes); ``--keep DIR`` keeps
   the 2-worker run's folder (the report's 5.2.1 numbers and figures come from it).

Run: ``.venv/bin/python bench/bench_dmp.py [--study] [--participants N] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from hristudy.plugins.dmp.control import TrackingController
from hristudy.plugins.dmp.dmp import DMP
from hristudy.plugins.dmp.pibbo import PIBBO, PIBBOConfig
from hristudy.plugins.dmp.promp import ProMP

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "plugins" / "dmp"))
from arm7 import GOALS, Q_START, START, jacobian


def timeit(fn, repeat: int = 20) -> float:
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def rk45_anchor(dmp: DMP, w: np.ndarray) -> None:
    c = dmp.config
    y0, g = START, GOALS[1]

    def rhs(t, s):
        x = min(t / c.tau, 1.0)
        f = np.exp(-c.gating_decay * t / c.tau) * (
            w @ np.exp(-0.5 * ((x - c.centres) / c.widths) ** 2)
        )
        gd = g + (y0 - g) * np.exp(-c.alpha_goal * t / c.tau)
        y, z = s[:3], s[3:]
        return np.concatenate([z / c.tau, (c.stiffness * (gd - y) - c.damping * z + f) / c.tau])

    solve_ivp(rhs, (0.0, dmp.t[-1]), np.concatenate([y0, np.zeros(3)]), t_eval=dmp.t)


ROOT = Path(__file__).resolve().parents[1]
ADAPT = ROOT / "studies" / "legible_adapt.toml"


def trial_time(trials: int = 15) -> float:
    """Wall time per trial of one reduced legible_adapt session (no habituation)."""
    from hristudy.core.registry import load_plugins
    from hristudy.core.session import run_session
    from hristudy.core.study.resolve import load_study

    plan = load_study(ADAPT, plugins=load_plugins(autoload=False))
    spec = plan.sessions[0]
    planner = spec.condition.components["planner"]
    params = {**planner.params, "habituation_trials": 0}
    condition = _replace_planner(spec.condition, params)
    spec = _replace(spec, condition=condition, trials=trials)
    t0 = time.perf_counter()
    result = run_session(spec, load_plugins(autoload=False))
    wall = time.perf_counter() - t0
    if result.error:
        raise RuntimeError(result.error)
    return wall / trials


def _replace(obj, **changes):
    from dataclasses import replace

    return replace(obj, **changes)


def _replace_planner(condition, params):
    comps = dict(condition.components)
    comps["planner"] = _replace(comps["planner"], params=params)
    return _replace(condition, components=comps)


def study_time(workers: int, participants: int | None, keep: Path | None = None) -> float:
    """Wall time of ``hristudy run studies/legible_adapt.toml`` with ``workers``.

    The run folder is kept as ``keep`` when given (it must not exist), else deleted.
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = str(keep) if keep is not None else tmp + "/r"
        cmd = [sys.executable, "-m", "hristudy.core.cli", "run", str(ADAPT), "--out", out]
        cmd += ["--workers", str(workers), "--no-progress"]
        if participants:
            cmd += ["--participants", str(participants)]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", action="store_true", help="also time the full 5.2.1 study")
    parser.add_argument("--participants", type=int, default=None, help="override (study)")
    parser.add_argument(
        "--keep", type=Path, default=None, help="keep the 2-worker study's run folder here"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    dmp = DMP()
    w = rng.normal(0, 9, (3, 5))
    wb = rng.normal(0, 9, (15, 3, 5))
    print("DMP rollout, 406 samples x 3 dims")
    one = timeit(lambda: dmp.rollout(w, START, GOALS[1]))
    batch = timeit(lambda: dmp.rollout(wb, START, GOALS[1]))
    print(f"  ours, one                  {1e3 * one:8.3f} ms")
    print(f"  ours, batch of 15          {1e3 * batch:8.3f} ms")
    print(f"  anchor: scipy RK45, one    {1e3 * timeit(lambda: rk45_anchor(dmp, w), 5):8.3f} ms")

    def one_update():
        opt = PIBBO(PIBBOConfig(initial_covar=80.0))
        r = np.random.default_rng(1)
        for _ in range(15):
            p = opt.propose(r)
            opt.commit(p, float(np.sum(p.weights**2)))

    print(f"PIBBO, one update (15 trials) {1e3 * timeit(one_update):7.3f} ms")

    demos = []
    for _ in range(30):
        n = int(rng.integers(80, 121))
        s = np.linspace(0, 1, n)[:, None]
        demos.append(START + (10 * s**3 - 15 * s**4 + 6 * s**5) * (GOALS[1] - START))
    model = ProMP().fit(demos, 0.01)
    t = np.arange(40) * 0.01
    y = demos[0][:40]
    print("ProMP: condition on 20 points + predict 50")
    est = timeit(lambda: model.condition(t, y).predict(50), 5)
    fixed = timeit(lambda: model.condition(t, y, duration=1.0).predict(50))
    print(f"  ours, duration estimated   {1e3 * est:8.3f} ms")
    print(f"  ours, fixed duration       {1e3 * fixed:8.3f} ms")
    try:
        from movement_primitives.promp import ProMP as MPProMP
    except ImportError:
        print("  anchor: movement_primitives not installed (dev extra)")
    else:
        idx = np.round(np.linspace(0, 39, 20)).astype(int)

        def anchor():
            ref = MPProMP(3, 10).from_weight_distribution(model.mean_w, model.cov_w)
            for i in idx:
                ref = ref.condition_position(y[i], np.diag(model.noise), t[i], 1.0)
            ref.mean_trajectory(np.linspace(0, 1, 50))

        print(f"  anchor: movement_primitives {1e3 * timeit(anchor):7.3f} ms (fixed duration)")

    ctrl = TrackingController()
    J = jacobian(Q_START)
    hand = START + np.array([0.0, 0.0, -0.1])
    step = lambda: ctrl.step(Q_START, START, J, START, np.zeros(3), hand=hand)  # noqa: E731
    print(f"Control step (IK + field + impedance) {1e6 * timeit(step, 200):6.1f} us")
    print(f"One legible_adapt trial (session of 15, wall) {1e3 * trial_time():7.1f} ms")
    if args.study:
        for workers in (1, 2):
            wall = study_time(workers, args.participants, args.keep if workers == 2 else None)
            print(f"legible_adapt study, {workers} worker(s): {wall:8.1f} s wall")


if __name__ == "__main__":
    main()
