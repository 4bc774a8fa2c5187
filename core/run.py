"""Run a resolved study into a run folder: execute missing sessions, assemble the table.

Ctrl-C (SIGINT) and SIGTERM stop a run cleanly: the workers are stopped (a hung one is
killed), every finished session stays stored, and :class:`RunInterrupted` says how to
resume.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .executor import ExecutorConfig, PluginConfig, execute
from .results import RunFolder, episodes_table, manifest, now
from .study.resolve import StudyPlan

__all__ = ["RunInterrupted", "RunOutcome", "run_study"]


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: its folder, tidy table and failed sessions.

    ``damaged`` lists the stored sessions found damaged on ``--resume`` (they were run
    again), as messages naming the file.
    """

    folder: RunFolder
    table: pd.DataFrame
    failures: list[dict]
    problems: list[str]
    ran: int
    skipped: int
    damaged: list[str] = field(default_factory=list)


class RunInterrupted(Exception):  # noqa: N818 - not an error
    """A run stopped by SIGINT or SIGTERM; the finished sessions are stored.

    Attributes
    ----------
    folder : RunFolder
        The run folder (resume it with ``--resume --out FOLDER``).
    finished, total : int
        Sessions stored so far, and the study's sessions.
    signum : int
        The signal that stopped the run.
    """

    def __init__(self, folder: RunFolder, finished: int, total: int, signum: int) -> None:
        self.folder, self.finished, self.total, self.signum = folder, finished, total, signum
        name = signal.Signals(signum).name
        super().__init__(
            f"interrupted ({name}): {finished} of {total} sessions finished and kept in "
            f"{folder.path}"
        )


def run_study(
    plan: StudyPlan,
    out: str | Path,
    *,
    resume: bool = False,
    executor: ExecutorConfig | None = None,
    plugin_config: PluginConfig | None = None,
    console: Any | None = None,
    argv: Sequence[str] = (),
) -> RunOutcome:
    """Run every session of ``plan`` not already finished in ``out``.

    Each session is stored as soon as it finishes; ``episodes.csv`` and ``manifest.json``
    are written at the end.

    Raises
    ------
    RunInterrupted
        On SIGINT or SIGTERM, after the workers have stopped.
    """
    executor = executor or ExecutorConfig()
    folder = RunFolder(out)
    folder.create(plan, resume=resume)
    stored = folder.scan() if resume else {}
    done = {key for key, problem in stored.items() if problem is None}
    damaged = sorted(p for p in stored.values() if p not in (None, "failed"))
    todo = [s for s in plan.sessions if s.key not in done]
    started = now()
    bar = _progress(console) if console is not None else nullcontext()
    failed = finished = 0
    with _stopped_by_signals() as stop:
        try:
            # the workers start before the progress display's thread: they can be forked
            results = execute(todo, plan.plugins, plugin_config, executor)
            with contextlib.closing(results), bar as progress:
                task = progress.add_task(plan.name, total=len(todo), failed=0) if progress else None
                for spec, result in results:
                    folder.write_session(spec, result)
                    failed += result.error is not None
                    finished += result.error is None
                    if progress is not None:
                        progress.update(task, advance=1, failed=failed)
        except KeyboardInterrupt:
            raise RunInterrupted(
                folder, len(done) + finished, len(plan.sessions), stop.signum
            ) from None
    table, failures, problems = episodes_table(plan, folder)
    folder.write_table(table)
    folder.write_manifest(
        manifest(plan, started=started, ended=now(), argv=argv, executor=executor.kind)
    )
    return RunOutcome(
        folder,
        table,
        failures,
        problems,
        ran=len(todo),
        skipped=len(plan.sessions) - len(todo),
        damaged=damaged,
    )


def _progress(console: Any) -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


class _Stop:
    signum: int = signal.SIGINT
    fired: bool = False


@contextlib.contextmanager
def _stopped_by_signals() -> Iterator[_Stop]:
    """SIGTERM (and SIGINT) raise KeyboardInterrupt in the main thread while running."""
    stop = _Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, _frame: Any) -> None:
        if stop.fired:  # a second signal must not break off stopping the workers
            return
        stop.signum, stop.fired = signum, True
        raise KeyboardInterrupt

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
