"""Run a resolved study into a run folder: execute missing sessions, assemble the table."""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from .executor import ExecutorConfig, PluginConfig, execute
from .results import RunFolder, episodes_table, manifest, now
from .study.resolve import StudyPlan

__all__ = ["RunOutcome", "run_study"]


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: its folder, tidy table and failed sessions."""

    folder: RunFolder
    table: pd.DataFrame
    failures: list[dict]
    problems: list[str]
    ran: int
    skipped: int


def run_study(
    plan: StudyPlan,
    out: str | Path,
    *,
    resume: bool = False,
    executor: ExecutorConfig | None = None,
    plugin_config: PluginConfig | None = None,
    console: Console | None = None,
    argv: Sequence[str] = (),
) -> RunOutcome:
    """Run every session of ``plan`` not already finished in ``out``.

    Each session is stored as soon as it finishes; ``episodes.csv`` and ``manifest.json``
    are written at the end.
    """
    executor = executor or ExecutorConfig()
    plugin_config = plugin_config or PluginConfig(extra=tuple(plan.file.study.plugins))
    folder = RunFolder(out)
    folder.create(plan, resume=resume)
    done = folder.finished() if resume else set()
    todo = [s for s in plan.sessions if s.key not in done]
    started = now()
    bar = (
        Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        if console is not None
        else nullcontext()
    )
    failed = 0
    with bar as progress:
        task = progress.add_task(plan.name, total=len(todo), failed=0) if progress else None
        for spec, result in execute(todo, plan.plugins, plugin_config, executor):
            folder.write_session(spec, result)
            failed += result.error is not None
            if progress is not None:
                progress.update(task, advance=1, failed=failed)
    table, failures, problems = episodes_table(plan, folder)
    folder.write_table(table)
    folder.write_manifest(
        manifest(plan, started=started, ended=now(), argv=argv, executor=executor.kind)
    )
    return RunOutcome(
        folder, table, failures, problems, ran=len(todo), skipped=len(plan.sessions) - len(todo)
    )
