"""Whole-study speed: simulated seconds per wall second of studies/accompany.toml.

Runs the study at reduced size (participants from the command line, default 2) with 1 and 2
local workers in the same process run and prints simulated seconds per wall second for each.
Run: ``.venv/bin/python bench/bench_study.py [participants]``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from hristudy.core.executor import ExecutorConfig
from hristudy.core.run import run_study
from hristudy.core.study.resolve import resolve_study

STUDY = Path(__file__).resolve().parents[1] / "studies" / "accompany.toml"


def main(participants: int = 2) -> None:
    plan = resolve_study(
        STUDY.read_text(), source=STUDY, overrides={"participants.count": participants}
    )
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            outcome = run_study(plan, Path(out) / "run", executor=ExecutorConfig(workers=workers))
            wall = time.perf_counter() - start
        simulated = float(outcome.table["duration"].sum())
        print(
            f"accompany, {len(plan.sessions)} sessions, {workers} worker(s): "
            f"{simulated:.0f} simulated s in {wall:.1f} wall s = {simulated / wall:.0f} "
            "simulated s per wall s"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
