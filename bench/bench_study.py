"""Whole-study speed: simulated seconds per wall second of studies/accompany.toml.

Runs the study at reduced size (participants from the command line, default 2) with 1 and 2
local workers and prints simulated seconds per wall second for each. Each of these runs in
a new process that resolves the study and runs it, as ``hristudy run`` does (so the
2-worker run inherits nothing an earlier run loaded or cached). With ``--baseline REV``
it first runs the same measurement on the code and study file of git revision ``REV`` (taken
with ``git archive`` into a temporary folder and imported in a subprocess instead of this
checkout), so both lines come from one run on one machine, side by side, and prints the
speed-up. The 1-worker line also gives the CPU time of the process that ran the sessions
and how much of it the MPC's QP solves took (``QPSolver.solve``: the back end the study's
planner uses, DAQP or OSQP, with its wrapper): on a machine shared with
other jobs the wall-clock rates move with their load (the two halves of a side-by-side run
do not see the same load), the CPU time much less.

``--split`` instead runs this checkout once on 1 worker and prints the CPU seconds spent in
each component's per-step method (``Simulator.step``, ``Estimator.update``,
``Predictor.predict``, ``Planner.plan``; nested calls, e.g. the QP solves inside a plan,
are listed separately and also counted in their caller) and the rest (scheduler, recording,
storing, start-up).

Run: ``.venv/bin/python bench/bench_study.py [participants] [--baseline REV | --split]``.
"""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_REDIRECT = """
import importlib.util, sys
from pathlib import Path
base = Path(sys.argv.pop(1))
class _Baseline:  # import hristudy.core / hristudy.plugins from the baseline tree
    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name in ("hristudy.core", "hristudy.plugins"):
            d = base / name.split(".")[1]
            return importlib.util.spec_from_file_location(
                name, d / "__init__.py", submodule_search_locations=[str(d)])
        return None
sys.meta_path.insert(0, _Baseline)
sys.argv[0] = str(base / "bench" / "bench_study.py")
exec(compile(Path(__file__ := sys.argv[0]).read_text(), __file__, "exec"))
"""


def measure(participants: int, study: Path, label: str, workers: int) -> list[float]:
    """Run ``study`` on ``workers`` workers; print and return simulated s per wall s (and,
    on 1 worker, per CPU s of this process: the sessions run in this process)."""
    from hristudy.core.executor import ExecutorConfig
    from hristudy.core.run import run_study
    from hristudy.core.study.resolve import resolve_study

    plan = resolve_study(
        study.read_text(), source=study, overrides={"participants.count": participants}
    )
    with tempfile.TemporaryDirectory() as out, _qp_clock() as qp_cpu:
        start, cpu = time.perf_counter(), time.process_time()
        outcome = run_study(plan, Path(out) / "run", executor=ExecutorConfig(workers=workers))
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    simulated = float(outcome.table["duration"].sum())
    rates, extra = [simulated / wall], ""
    if workers == 1:  # CPU time counts the work, not the other jobs on the machine
        rates.append(simulated / cpu)
        extra = (
            f" ({cpu:.1f} CPU s = {rates[1]:.0f} simulated s per CPU s, of which "
            f"{qp_cpu[0]:.2f} CPU s in {qp_cpu[1]} QP solves)"
        )
    print(
        f"{label}accompany, {len(plan.sessions)} sessions, {workers} worker(s): "
        f"{simulated:.0f} simulated s in {wall:.1f} wall s = {simulated / wall:.0f} "
        f"simulated s per wall s{extra}",
        flush=True,
    )
    return rates


@contextlib.contextmanager
def _qp_clock():
    """CPU seconds and count of the MPC's QP solves in this process while in the block."""
    from hristudy.plugins.mpc.qp import QPSolver

    total = [0.0, 0]
    original = QPSolver.solve

    def timed(self, *args, **kwargs):
        start = time.thread_time()
        try:
            return original(self, *args, **kwargs)
        finally:
            total[0] += time.thread_time() - start
            total[1] += 1

    QPSolver.solve = timed
    try:
        yield total
    finally:
        QPSolver.solve = original


def split(participants: int, study: Path) -> None:
    """Print the CPU seconds of each component class's per-step method (module docstring)."""
    from hristudy.core.executor import ExecutorConfig
    from hristudy.core.run import run_study
    from hristudy.core.study.resolve import resolve_study
    from hristudy.plugins.mpc.qp import QPSolver

    plan = resolve_study(
        study.read_text(), source=study, overrides={"participants.count": participants}
    )
    totals: dict[str, float] = {}
    patched = []

    def timed(owner: type, name: str, label: str) -> None:
        original = owner.__dict__[name]

        def wrapper(*args, **kwargs):
            start = time.thread_time()
            try:
                return original(*args, **kwargs)
            finally:
                totals[label] = totals.get(label, 0.0) + time.thread_time() - start

        setattr(owner, name, wrapper)
        patched.append((owner, name, original))

    for cls in plan.plugins.session_classes(plan.sessions):
        for name in ("step", "update", "predict", "plan"):
            owner = next((c for c in cls.__mro__ if name in c.__dict__), None)
            done = any(o is owner and n == name for o, n, _ in patched)
            if owner is not None and owner.__module__.startswith("hristudy.plugins") and not done:
                timed(owner, name, f"{cls.__name__}.{name}")
    timed(QPSolver, "solve", "QPSolver.solve (inside plan)")
    try:
        with tempfile.TemporaryDirectory() as out:
            cpu = time.process_time()
            run_study(plan, Path(out) / "run", executor=ExecutorConfig(workers=1))
            cpu = time.process_time() - cpu
    finally:
        for owner, name, original in patched:
            setattr(owner, name, original)
    print(f"accompany, {len(plan.sessions)} sessions, 1 worker: {cpu:.2f} CPU s")
    for label, seconds in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {label:<40} {seconds:6.2f} CPU s")
    outer = sum(v for k, v in totals.items() if "inside" not in k)
    print(f"  {'rest (scheduler, recording, storing)':<40} {cpu - outer:6.2f} CPU s")


def _fresh(participants: int, label: str, workers: int, tree: Path | None) -> list[float]:
    """:func:`measure` in a new process (as the command line runs a study: nothing loaded or
    cached by an earlier run), from this checkout or from the source ``tree``."""
    inner = [str(participants), "--inner", label, "--workers", str(workers)]
    if tree is None:
        command = [sys.executable, __file__, *inner]
    else:
        command = [sys.executable, "-c", _REDIRECT, str(tree), *inner]
    out = subprocess.run(command, check=True, capture_output=True, text=True, cwd=ROOT)
    print(out.stdout.strip().splitlines()[0], flush=True)
    return [float(x) for x in out.stdout.strip().splitlines()[-1].split()]


def side_by_side(participants: int, rev: str | None) -> None:
    """1 and 2 workers, of revision ``rev`` (if given) and then of this checkout."""
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        if rev:
            archive = Path(tmp) / "rev.tar"
            subprocess.run(
                ["git", "-C", str(ROOT), "archive", "-o", str(archive), rev, "core", "plugins",
                 "studies"],
                check=True,
            )  # fmt: skip
            with tarfile.open(archive) as tar:
                tar.extractall(Path(tmp) / "tree", filter="data")
            tree = Path(tmp) / "tree"
            (tree / "bench").mkdir()
            (tree / "bench" / "bench_study.py").write_text(Path(__file__).read_text())
            runs["old"] = [_fresh(participants, f"baseline {rev}: ", w, tree) for w in (1, 2)]
        label = "this checkout: " if rev else ""
        runs["new"] = [_fresh(participants, label, w, None) for w in (1, 2)]
    if rev:
        (old1, old_cpu), (old2,) = runs["old"]
        (new1, new_cpu), (new2,) = runs["new"]
        print(
            f"speed-up over {rev}: {new1 / old1:.2f}x (1 worker), {new2 / old2:.2f}x "
            f"(2 workers), {new_cpu / old_cpu:.2f}x (1 worker, CPU time)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("participants", nargs="?", type=int, default=2)
    ap.add_argument("--baseline", help="git revision to measure side by side")
    ap.add_argument("--split", action="store_true", help="CPU per component method")
    ap.add_argument("--inner", help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    study = Path(__file__).resolve().parents[1] / "studies" / "accompany.toml"
    if args.split:
        split(args.participants, study)
    elif args.inner is not None:  # one measurement, in its own process
        rates = measure(args.participants, study, args.inner, args.workers)
        print(" ".join(f"{r:.6g}" for r in rates))
    else:
        side_by_side(args.participants, args.baseline)


if __name__ == "__main__":
    main()
