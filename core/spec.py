"""The session specification: what the study layer produces and the engine consumes.

A :class:`SessionSpec` is plain, frozen data (names, validated parameters, seeds, the
schedule): it can be hashed, pickled to any worker and stored. It holds no live object, so
building one never constructs a component and running one never reads the study file.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from functools import cached_property
from typing import Any

from . import __version__
from .scheduler import Schedule

__all__ = ["ComponentChoice", "Condition", "SessionSpec"]


@dataclass(frozen=True)
class ComponentChoice:
    """A registered component or metric name with its (validated) parameters.

    Attributes
    ----------
    name : str
        Registered name.
    params : Mapping[str, Any]
        Validated parameters, JSON-ready (artifact paths absolute).
    artifacts : Mapping[str, str]
        SHA-256 of every input file named by an artifact parameter, by parameter name, so
        that changing a file changes the key of every session that uses it.
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)
    artifacts: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Condition:
    """One full set of component choices.

    Attributes
    ----------
    name : str
        Condition name (``level+level`` for crossed factors).
    components : Mapping[str, ComponentChoice]
        Estimator, predictor and planner choices by kind (the estimator and predictor are
        optional).
    levels : Mapping[str, str]
        Factor levels the condition crosses.
    world : ComponentChoice | None
        The simulator with this condition's parameters (``[world]`` with the condition's
        and its levels' ``world`` tables merged on).
    """

    name: str
    components: Mapping[str, ComponentChoice]
    levels: Mapping[str, str] = field(default_factory=dict)
    world: ComponentChoice | None = None


@dataclass(frozen=True)
class SessionSpec:
    """Everything needed to run one participant under one condition, anywhere."""

    study: str
    seed: int
    participant: int
    traits: Mapping[str, Any]
    session_index: int
    condition: Condition
    world: ComponentChoice
    schedule: Schedule
    trials: int
    metrics: tuple[ComponentChoice, ...]
    plugins: tuple[str, ...] = ()
    versions: tuple[tuple[str, str], ...] = ()
    group: str = ""

    @cached_property
    def key(self) -> str:
        """Content hash of the resolved specification, with hristudy's and the plugin
        distributions' versions (a new plugin release re-runs the sessions on resume) and
        the artifact files' hashes (computed once per specification)."""
        payload = json.dumps([__version__, asdict(self)], sort_keys=True, default=repr)
        return hashlib.sha256(payload.encode()).hexdigest()[:20]
