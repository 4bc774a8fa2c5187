"""The run folder: resolved study, manifest, finished sessions, episodes.csv, summary.

Layout::

    RUN/study.toml        the study file as given
    RUN/resolved.json     conditions with every parameter, participants' traits and orders
    RUN/manifest.json     versions, git commit, platform, seed, times, command
    RUN/sessions/KEY/     one folder per finished session: session.json, trial-N.npz
    RUN/episodes.csv      tidy table: one row per participant x condition x trial
    RUN/summary.txt       the console summary as text

Every file is written to a temporary name and renamed into place, and a session folder is
renamed into ``sessions/`` only when complete, so a killed run leaves no half-written file.
``--resume`` skips the sessions whose content hash (folder name) is already there.
"""

from __future__ import annotations

import io
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__
from .columns import BASE_COLUMNS
from .session import SessionResult
from .spec import SessionSpec
from .study.resolve import StudyPlan

__all__ = ["RunFolder", "RunFolderError", "episodes_table"]

# The process umask (reading it means setting it), for files made by mkstemp/mkdtemp (0600).
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder."""
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; results are for sharing
        with os.fdopen(fd, mode) as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# Zip entry time of every stored array: the same session gives the same bytes on any day.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
# An array is deflated when a sample of it shrinks below this fraction: positions and
# velocities (float64 noise) barely shrink and would cost most of the compression time.
_DEFLATE_BELOW = 0.9
_SAMPLE = 8192


def save_arrays(path: Path, arrays: Mapping[str, Any]) -> None:
    """Store named arrays as an ``.npz`` file that :func:`numpy.load` reads.

    Like :func:`numpy.savez_compressed` (one ``NAME.npy`` entry per array, in order), but
    deflated at level 1 and only the arrays that compress (judged on a sample of their
    first bytes); the others are stored as they are. That is about a fifth of
    ``savez_compressed``'s time for files about a tenth larger (a study's walks: 640 instead
    of 590 kB per trial).
    """
    with zipfile.ZipFile(path, "w", allowZip64=True) as archive:
        for name, value in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(value), allow_pickle=True)
            data = buffer.getbuffer()
            sample = bytes(data[:_SAMPLE])
            deflate = len(zlib.compress(sample, 1)) < _DEFLATE_BELOW * len(sample)
            archive.writestr(
                zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME),
                data,
                compress_type=zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED,
                compresslevel=1 if deflate else None,
            )


class RunFolderError(ValueError):
    """A run folder that cannot be used as asked: damaged files, or another study's run."""


class RunFolder:
    """A run's results folder."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.sessions = self.path / "sessions"

    def create(self, plan: StudyPlan, *, resume: bool) -> None:
        """Create the folder (or reopen it with ``resume``) and write the study files.

        Raises
        ------
        FileExistsError
            The folder holds files and ``resume`` is false.
        RunFolderError
            ``resume`` into a run of another study or seed.
        """
        if self.path.exists() and not self.path.is_dir():
            raise RunFolderError(f"run folder {self.path} is a file")
        if self.path.exists() and any(self.path.iterdir()) and not resume:
            raise FileExistsError(
                f"run folder {self.path} exists and is not empty; pass --resume to finish it "
                "or choose another --out"
            )
        if resume:
            self._check_same_study(plan)
        if self.sessions.exists() and not self.sessions.is_dir():
            self.sessions.unlink()
        self.sessions.mkdir(parents=True, exist_ok=True)
        for stale in self.sessions.glob(".tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)
        write_atomic(self.path / "study.toml", plan.text)
        write_atomic(self.path / "resolved.json", json.dumps(resolved(plan), indent=2) + "\n")

    def _check_same_study(self, plan: StudyPlan) -> None:
        """``--resume`` finishes the same study with the same seed, never mixes two."""
        stored = self.path / "resolved.json"
        if not stored.exists():
            return
        try:
            study = json.loads(stored.read_text())["study"]
            name, seed = study["name"], study["seed"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RunFolderError(
                f"{stored}: damaged ({type(exc).__name__}); cannot tell which study the run "
                "is of, so it cannot be resumed; choose another --out"
            ) from None
        ours = (plan.file.study.name, plan.file.study.seed)
        if (name, seed) != ours:
            raise RunFolderError(
                f"{self.path} is a run of study {name!r} with seed {seed}, not of study "
                f"{ours[0]!r} with seed {ours[1]}; --resume only finishes the same study "
                "(choose another --out)"
            )

    def finished(self) -> set[str]:
        """Keys of the sessions stored intact and without error."""
        return {key for key, problem in self.scan().items() if problem is None}

    def scan(self) -> dict[str, str | None]:
        """Every stored session by key: None when intact and finished, else why it is not
        (``"failed"`` or what is damaged)."""
        found: dict[str, str | None] = {}
        for entry in sorted(self.sessions.iterdir()) if self.sessions.is_dir() else ():
            if entry.name.startswith("."):
                continue
            try:
                meta = self.read_session(entry.name)
            except RunFolderError as exc:
                found[entry.name] = str(exc)
                continue
            if meta is None:
                found[entry.name] = f"{entry / 'session.json'}: missing"
            else:
                found[entry.name] = None if meta["error"] is None else "failed"
        return found

    def write_session(self, spec: SessionSpec, result: SessionResult) -> None:
        """Store a session (rows, series, error) atomically under its key."""
        tmp = Path(tempfile.mkdtemp(dir=self.sessions, prefix=f".tmp-{result.key}-"))
        try:
            tmp.chmod(0o777 & ~_UMASK)
            for trial, arrays in enumerate(result.series):
                save_arrays(tmp / f"trial-{trial}.npz", arrays)
            for kind, arrays in result.exports.items():
                save_arrays(tmp / f"{kind}.npz", arrays)
            meta = {
                "key": result.key,
                "participant": spec.participant,
                "condition": spec.condition.name,
                "order": spec.session_index,
                "group": spec.group,
                "levels": dict(spec.condition.levels),
                "rows": result.rows,
                "error": result.error,
                "traceback": result.traceback,
                "wall_time": result.wall_time,
            }
            (tmp / "session.json").write_text(json.dumps(meta, indent=1, allow_nan=True))
            final = self.sessions / result.key
            if final.is_dir() and not final.is_symlink():
                shutil.rmtree(final)
            elif final.exists() or final.is_symlink():  # a damaged run: a file in its place
                final.unlink()
            os.replace(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def read_session(self, key: str) -> dict[str, Any] | None:
        """The stored ``session.json`` of a key, or None when the session is not stored.

        Raises
        ------
        RunFolderError
            The session's folder is damaged: a file in its place, an unreadable or
            truncated ``session.json``, or a missing ``trial-N.npz``.
        """
        folder = self.sessions / key
        if not folder.exists():
            return None
        if not folder.is_dir():
            raise RunFolderError(f"{folder}: damaged run folder: a file, not a session folder")
        path = folder / "session.json"
        if not path.exists():
            return None
        try:
            meta = json.loads(path.read_text())
            rows, error = meta["rows"], meta["error"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RunFolderError(f"{path}: damaged ({type(exc).__name__}: {exc})") from None
        if error is None:
            for trial in range(len(rows)):
                if not (folder / f"trial-{trial}.npz").is_file():
                    raise RunFolderError(f"{folder / f'trial-{trial}.npz'}: missing")
        return meta

    def load_series(self, series_file: str) -> Mapping[str, np.ndarray]:
        """The time series of an episode, by its ``series_file`` column."""
        with np.load(self.path / series_file) as data:
            return {k: data[k] for k in data.files}

    def load_exports(self, kind: str = "planner") -> list[dict[str, Any]]:
        """What learning components exported at the end of each finished session.

        Parameters
        ----------
        kind : str
            ``"planner"`` or ``"simulator"``.

        Returns
        -------
        list of dict
            One entry per session that stored ``KIND.npz``, in folder order:
            ``participant``, ``condition``, ``group``, ``key`` and ``arrays`` (name to array),
            e.g. to collect converged DMP weights across sessions.
        """
        found = []
        for folder in sorted(self.sessions.iterdir()) if self.sessions.exists() else ():
            path = folder / f"{kind}.npz"
            meta = self.read_session(folder.name) if not folder.name.startswith(".") else None
            if meta is None or meta["error"] is not None or not path.exists():
                continue
            with np.load(path) as data:
                arrays = {k: data[k] for k in data.files}
            found.append(
                {
                    "participant": meta["participant"],
                    "condition": meta["condition"],
                    "group": meta.get("group", ""),
                    "key": folder.name,
                    "arrays": arrays,
                }
            )
        return found

    def write_table(self, table: pd.DataFrame) -> None:
        """Write ``episodes.csv`` atomically."""
        write_atomic(self.path / "episodes.csv", table.to_csv(index=False, lineterminator="\n"))

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        """Write ``manifest.json`` atomically."""
        write_atomic(self.path / "manifest.json", json.dumps(manifest, indent=2) + "\n")


def resolved(plan: StudyPlan) -> dict[str, Any]:
    """The resolved study: everything a session depends on, with every default filled in."""
    first = plan.sessions[0] if plan.sessions else None
    return {
        "study": plan.file.study.model_dump(),
        "world": asdict(first.world) if first else None,
        "schedule": asdict(first.schedule) if first else None,
        "conditions": [asdict(c) for c in plan.conditions],
        "factors": plan.factors,
        "participants": [
            {"id": p, "traits": traits, "order": order}
            for p, (traits, order) in enumerate(zip(plan.traits, plan.orders, strict=True))
        ],
        "metrics": [asdict(m) for m in first.metrics] if first else [],
        "analyses": [a.model_dump() for a in plan.file.analyses],
        "overrides": dict(plan.overrides),
    }


def episodes_table(plan: StudyPlan, run: RunFolder) -> tuple[pd.DataFrame, list[dict], list[str]]:
    """Assemble the tidy table from stored sessions, in the plan's session order.

    Returns
    -------
    table : pandas.DataFrame
        Base columns, then factor columns, then metric columns (sorted by name).
    failures : list of dict
        ``participant``, ``condition``, ``error``, ``traceback`` of failed or missing sessions.
    problems : list of str
        Exclusion rules that could not be applied (e.g. naming a metric the run lacks).
    """
    rows: list[dict[str, Any]] = []
    failures = []
    metric_names: set[str] = set()
    for spec in plan.sessions:
        meta = run.read_session(spec.key)
        if meta is None or meta["error"] is not None:
            failures.append(
                {
                    "participant": spec.participant,
                    "condition": spec.condition.name,
                    "error": meta["error"] if meta else "not run",
                    "traceback": meta["traceback"] if meta else "",
                }
            )
            continue
        for trial, values in enumerate(meta["rows"]):
            metric_names.update(values)
            row = {
                "participant": spec.participant,
                "group": spec.group,
                "condition": spec.condition.name,
                "order": spec.session_index,
                "trial": trial,
                "excluded": "",
                "excluded_from": "",
                "series_file": f"sessions/{spec.key}/trial-{trial}.npz",
            }
            row |= {f: spec.condition.levels.get(f, "") for f in plan.factors}
            row |= values
            rows.append(row)
    columns = [*BASE_COLUMNS, *plan.factors, *sorted(metric_names)]
    table = pd.DataFrame(rows, columns=columns)
    # Study order, not order of appearance, for every table and plot of the analyses.
    table["condition"] = pd.Categorical(table["condition"], [c.name for c in plan.conditions])
    for factor, levels in plan.file.factors.items():
        table[factor] = pd.Categorical(table[factor], [*levels, ""])
    problems = apply_exclusions(plan, table)
    return table, failures, problems


def metric_columns(plan: StudyPlan, table: pd.DataFrame) -> list[str]:
    """The metric columns of a results table (after the base and factor columns)."""
    return list(table.columns[len(BASE_COLUMNS) + len(plan.factors) :])


def apply_exclusions(plan: StudyPlan, table: pd.DataFrame) -> list[str]:
    """Fill the ``excluded`` and ``excluded_from`` columns from the exclusion rules.

    A rule without ``only`` excludes the participant from every analysis (``excluded`` holds
    the first such rule's reason). A rule with ``only`` excludes them from the analyses of
    those metrics: ``excluded_from`` holds a JSON object metric -> reason.

    Returns the rules that could not be applied, as messages naming the rule.
    """
    problems = []
    metrics = metric_columns(plan, table)
    for i, rule in enumerate(plan.file.participants.exclude):
        if rule.ids is not None:
            hit = set(rule.ids)
        elif rule.metric not in metrics:
            from .suggest import did_you_mean

            problems.append(
                f"participants.exclude.{i}.metric: {rule.metric!r} is not a metric column of "
                f"the results{did_you_mean(rule.metric, metrics)}; the rule was not applied "
                "(fix the study and re-analyse with `hristudy report RUN --study FILE`)"
            )
            continue
        else:
            means = table.groupby("participant")[rule.metric].mean()
            mask = pd.Series(False, index=means.index)
            if rule.above is not None:
                mask |= means > rule.above
            if rule.below is not None:
                mask |= means < rule.below
            hit = set(means.index[mask])
        if rule.only is not None:
            unknown = [m for m in rule.only if m not in metrics]
            if unknown:
                from .suggest import did_you_mean

                problems.append(
                    f"participants.exclude.{i}.only: {unknown[0]!r} is not a metric column of "
                    f"the results{did_you_mean(unknown[0], metrics)}; the rule was not applied"
                )
                continue
            rows = table["participant"].isin(hit)
            table.loc[rows, "excluded_from"] = [
                _scoped(current, rule.only, rule.reason)
                for current in table.loc[rows, "excluded_from"]
            ]
            continue
        free = table["excluded"] == ""
        table.loc[free & table["participant"].isin(hit), "excluded"] = rule.reason
    return problems


def _scoped(current: str, metrics: list[str], reason: str) -> str:
    """Add metric -> reason entries to an ``excluded_from`` cell (an earlier rule wins)."""
    scoped = json.loads(current) if current else {}
    for metric in metrics:
        scoped.setdefault(metric, reason)
    return json.dumps(scoped, sort_keys=True)


def manifest(
    plan: StudyPlan, *, started: datetime, ended: datetime, argv: Iterable[str], executor: str
) -> dict[str, Any]:
    """Provenance of a run.

    ``hristudy_commit`` is the commit of the hristudy source that ran (None when installed
    from a release); ``study_commit`` is the commit of the repository holding the study
    file, with ``study_repo`` its top folder (None when the file is in none).
    """
    import importlib.metadata

    study_folder = plan.source.resolve().parent if plan.source else None
    study_repo = study_commit = None
    if study_folder:  # one git call for both, unless there is no commit (or no repository)
        found = _git(study_folder, "rev-parse", "--show-toplevel", "HEAD")
        if found and "\n" in found:
            study_repo, study_commit = found.splitlines()
        else:
            study_repo = _git(study_folder, "rev-parse", "--show-toplevel")
    libraries = plan.plugins.dependencies(plan.plugins.session_classes(plan.sessions))
    return {
        "study": plan.name,
        "seed": plan.file.study.seed,
        "hristudy": __version__,
        "plugins": plan.plugins.plugin_names(),
        "distributions": plan.plugins.distributions(),
        # the plugins' packages, what they require, and the libraries the study's
        # components import (registry.Plugins.dependencies)
        "libraries": libraries,
        "hristudy_commit": _source_commit(),
        "study_repo": study_repo,
        "study_commit": study_commit,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": libraries.get("numpy") or importlib.metadata.version("numpy"),
        "executor": executor,
        "command": list(argv),
        "started": started.isoformat(),
        "ended": ended.isoformat(),
        "sessions": len(plan.sessions),
        "artifacts": artifacts(plan),
    }


def artifacts(plan: StudyPlan) -> list[dict[str, str]]:
    """Every input file the study's components read: path, SHA-256 and where it is named."""
    found: dict[tuple[str, str], set[str]] = {}
    for condition in plan.conditions:
        choices = dict(condition.components)
        if condition.world is not None:
            choices["simulator"] = condition.world
        for kind, choice in choices.items():
            for param, digest in choice.artifacts.items():
                key = (str(choice.params[param]), digest)
                found.setdefault(key, set()).add(f"{kind} {choice.name!r} {param}")
    return [
        {"path": path, "sha256": digest, "used_by": sorted(users)}
        for (path, digest), users in sorted(found.items())
    ]


def now() -> datetime:
    """The current time, in UTC."""
    return datetime.now(UTC)


def _source_commit() -> str | None:
    """The commit of hristudy's own source, when it runs from a git checkout (an editable
    install); ``+dirty`` when its files differ from the commit."""
    here = Path(__file__).resolve().parent
    if _git(here, "ls-files", "--error-unmatch", Path(__file__).name) is None:
        return None  # installed copy, even one inside some repository's folder
    commit = _git(here, "rev-parse", "HEAD")
    dirty = _git(here.parent, "status", "--porcelain", "--", "core", "plugins")
    return f"{commit}+dirty" if commit and dirty else commit


def _git(folder: Path, *args: str) -> str | None:
    """Output of ``git -C folder ARGS``, or None outside a repository."""
    try:
        out = subprocess.run(
            ["git", "-C", str(folder), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else None
