"""The console summary of a run: header, analyses, failures, plugin sections."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd
from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

from .analysis import default_descriptives, run_analyses, to_rich
from .results import RunFolder, metric_columns
from .study.resolve import StudyPlan

__all__ = ["RunView", "analyse", "summary"]


@dataclass(frozen=True)
class RunView:
    """What summary sections (the ``hristudy_summary_sections`` hook) get to look at."""

    plan: StudyPlan
    table: pd.DataFrame
    failures: list[dict]
    folder: RunFolder
    problems: list[str] = field(default_factory=list)


def analyse(view: RunView) -> list[Any]:
    """The study's analyses, or descriptives of every metric when it declares none."""
    if view.plan.file.analyses:
        return run_analyses(view.plan.file.analyses, view.table, view.folder.load_series)
    return default_descriptives(view.table, metric_columns(view.plan, view.table))


def summary(view: RunView, results: list[Any] | None = None) -> RenderableType:
    """The whole summary as one rich renderable."""
    plan, table = view.plan, view.table
    results = analyse(view) if results is None else results
    excluded = table.loc[table["excluded"] != "", ["participant", "excluded"]].drop_duplicates()
    head = Text.assemble(
        (f"{plan.name}", "bold"),
        f"  seed {plan.file.study.seed} · {plan.file.participants.total} participants · "
        f"{len(plan.conditions)} conditions · {plan.file.study.trials} trials/session · "
        f"{len(plan.sessions) - len(view.failures)}/{len(plan.sessions)} sessions finished",
    )
    parts: list[RenderableType] = [head]
    if plan.file.study.description:
        parts.append(Text(plan.file.study.description, style="italic"))
    for problem in view.problems:
        parts.append(Text(f"error: {problem}", style="bold red"))
    for pid, reason in excluded.itertuples(index=False):
        parts.append(Text(f"participant {pid} excluded: {reason}", style="yellow"))
    parts += [to_rich(r) for r in results]
    if view.failures:
        parts.append(failures_table(view.failures))
    for section in plan.plugins.pm.hook.hristudy_summary_sections(run=view):
        parts += list(section or [])
    return Group(*parts)


def failures_table(failures: list[dict]) -> Table:
    """Failed sessions with their error."""
    table = Table(title="Failed sessions", title_style="bold red", title_justify="left")
    for column in ("participant", "condition", "error"):
        table.add_column(column, overflow="fold")
    for f in failures:
        table.add_row(str(f["participant"]), f["condition"], f["error"])
    return table
