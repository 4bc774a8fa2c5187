"""Benchmark: the ``mpc`` planner's SQP beside CasADi + IPOPT on the same problems.

A closed loop on the paper's field (REFERENCE A obstacles): a scripted human walks from
(10, 3.33) towards the first destinations past the small circle; the robot runs ``mpc``.
At every control step the *same* problem (eq. 6) is also solved by IPOPT (CasADi Opti, built
once, parameters updated, warm-started from its shifted previous solution) at a matched
tolerance: IPOPT's ``tol`` equals the SQP's relative stopping tolerance ``sqp_rtol`` (and
``--ipopt-tol`` sets another). For each QP back end (``--solver``: DAQP, the default, and
OSQP) it prints the time per plan beside the time spent inside the QP solver (issue 12's
goal for OSQP: a plan at most 2x the solver's time; the ratio of the means, and the median
of the per-plan ratios, which a plan preempted by other jobs on a loaded machine moves
less), the speed ratio against IPOPT (goal: SQP >= 3x faster) and the cost difference
(goal: within 1 %), and the solver's own iterations per QP.

Run: ``.venv/bin/python bench/bench_mpc.py [--steps 80] [--objective 2014] [--solver daqp]
[--ipopt-tol T]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hristudy.core.types import Ball, Participant, Prediction, Sector, World
from hristudy.plugins.mpc import MPCPlanner
from hristudy.plugins.mpc.reference import IpoptReference
from hristudy.plugins.mpc.scene import rollout

OBSTACLES = (
    Sector(np.array([100.0, 33.0]), 20.0, np.pi / 2, 3 * np.pi / 2),
    Sector(np.array([65.0, 100.0]), 20.0, np.pi, 2 * np.pi),
    Sector(np.array([0.0, 65.0]), 20.0, -np.pi / 2, np.pi / 2),
    Ball(np.array([73.3, 13.3]), 3.33),
)
WAYPOINTS = np.array([[10.0, 3.33], [30.0, 20.0], [60.0, 8.0], [76.7, 4.0], [85.0, 15.0]])


def human_at(t: np.ndarray, speed: float = 1.5) -> np.ndarray:
    """Position along the polyline ``WAYPOINTS`` at constant speed."""
    seg = np.diff(WAYPOINTS, axis=0)
    length = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.clip(np.asarray(t) * speed, 0.0, cum[-1])
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    return WAYPOINTS[i] + ((s - cum[i]) / length[i])[..., None] * seg[i]


def run(steps: int, objective: str, solver: str, ipopt_tol: float | None = None) -> None:
    world = World("unicycle", 0.05, np.array([[0, 100], [0, 100]]), obstacles=OBSTACLES)
    mpc = MPCPlanner(objective=objective, solver=solver)
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    tol = mpc.params.sqp_rtol if ipopt_tol is None else ipopt_tol
    ref = IpoptReference(mpc.settings(), mpc._shapes, tol=tol)
    dt, N = mpc.params.dt, mpc.params.horizon
    robot = np.array([6.67, 3.33, 0.0, 1.0])
    t_sqp, t_qp, t_ipopt, rel, iters, skipped = [], [], [], [], [], 0
    qp_iters = []  # the QP solver's own iterations (ADMM steps, active-set changes) per QP
    qp, qp_solve = mpc._sqp.qp, mpc._sqp.qp.solve

    def counted(*args, **kwargs):
        result = qp_solve(*args, **kwargs)
        qp_iters.append(result.iters)
        return result

    qp.solve = counted
    # the closed loop with the SQP, then IPOPT on the same problems in the same order (its
    # warm start is its own previous solution): each solver timed in a loop of its own, so
    # neither runs with caches the other has just evicted (interleaved, both plans took
    # about twice as long on the bench machine)
    problems, actions = [], []
    for k in range(steps):
        t = k * dt
        pred = Prediction(t, dt, mean=human_at(t + dt * np.arange(1, N + 1)))
        prob = mpc.problem(t, robot, pred, None)
        t0 = time.perf_counter()
        act = mpc.solve(t, prob)
        t_sqp.append(time.perf_counter() - t0)
        t_qp.append(mpc._sqp.qp.solve_time)
        problems.append(prob)
        actions.append(act)
        robot = rollout(robot, act.u[None], dt)[1]
    U_ref = np.zeros((N, 2))
    for prob, act in zip(problems, actions, strict=True):
        t0 = time.perf_counter()
        U_ref, ref_cost, ok = ref.solve(prob, np.vstack([U_ref[1:], U_ref[-1:]]))
        t_ipopt.append(time.perf_counter() - t0)
        if ok and act.info["horizon"] == N:
            rel.append((act.info["cost"] - ref_cost) / max(abs(ref_cost), 1.0))
            iters.append(act.info["sqp_iters"])
        else:
            skipped += 1
            U_ref = np.zeros((N, 2))
    ts, ti = np.array(t_sqp[1:]) * 1e3, np.array(t_ipopt[1:]) * 1e3  # drop the set-up step
    tq = np.array(t_qp[1:]) * 1e3
    rel = np.array(rel) * 100
    print(
        f"objective {objective}, QP solver {solver}, {steps} control steps, horizon {N}, "
        f"dt {dt} s, IPOPT tol {tol:g} (SQP rtol {mpc.params.sqp_rtol:g}, QP eps "
        f"{mpc.params.qp_eps:g})"
    )
    name = solver.upper()
    print(f"  SQP/{name} : mean {ts.mean():7.2f} ms  median {np.median(ts):7.2f} ms  "
          f"max {ts.max():7.2f} ms  (SQP iterations mean {np.mean(iters):.1f})")  # fmt: skip
    print(f"  inside {name}: mean {tq.mean():7.2f} ms per plan; plan / solver time "
          f"{ts.mean() / tq.mean():.2f}x  (median over plans {np.median(ts / tq):.2f}x); "
          f"outside the solver {ts.mean() - tq.mean():.2f} ms per plan")  # fmt: skip
    lo, med, hi = np.percentile(qp_iters, [10, 50, 90])
    print(f"  {name} iterations per QP: median {med:.0f} (10-90 %: {lo:.0f}-{hi:.0f}), "
          f"{len(qp_iters)} QPs")  # fmt: skip
    print(f"  IPOPT    : mean {ti.mean():7.2f} ms  median {np.median(ti):7.2f} ms  "
          f"max {ti.max():7.2f} ms")  # fmt: skip
    print(f"  ratio IPOPT/SQP (mean time): {ti.mean() / ts.mean():.2f}x  (goal >= 3x)")
    print(f"  cost SQP vs IPOPT: mean {rel.mean():+.3f} %  max {rel.max():+.3f} %  "
          f"min {rel.min():+.3f} %  (goal within 1 %; relative to max(J_ipopt, 1); "
          f"{skipped} steps not compared)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=80)
    ap.add_argument("--objective", choices=["2014", "2015", "both"], default="both")
    ap.add_argument("--solver", choices=["daqp", "osqp", "both"], default="both")
    ap.add_argument("--ipopt-tol", type=float, default=None, help="default: the SQP's rtol")
    args = ap.parse_args()
    for obj in ("2014", "2015") if args.objective == "both" else (args.objective,):
        for solver in ("daqp", "osqp") if args.solver == "both" else (args.solver,):
            run(args.steps, obj, solver, args.ipopt_tol)


if __name__ == "__main__":
    main()
