"""Conformance kit: checks every component and metric class must pass (shipped or third-party).

Use it in a test module as a pytest parametrisation (as scikit-learn's
``parametrize_with_checks``)::

    from hristudy.core.testing import parametrize_with_checks

    @parametrize_with_checks(
        [MyEstimator, (MyPlanner, {"horizon": 5}), MyMetric],
        expected_failures={"check_picklable": "holds a solver handle"},
    )
    def test_conformance(check):
        check()

or without pytest, from the environment that runs studies::

    hristudy check my-estimator my-planner my_metric

An item is a class, a configured instance, ``(class, params)`` or ``(class, params,
{check_name: reason})`` (expected failures of that item, with their reason). A component is
exercised in short episodes through the real scheduler, with partner components for the
other kinds; a metric is computed on such an episode. Partners are chosen automatically from
the installed plugins (the first registered class whose capabilities fit) unless given with
``partners={"simulator": MySim, ...}``.

Every real session also runs :func:`passive_checks` on its first episode (as Gymnasium
wraps every environment in its passive checker): a component that breaks an output rule
fails its session with a message naming the rule.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import math
import pickle
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, TextIO

import numpy as np

from .components import KINDS, PROVIDER_OF_FAMILY, Component, unmet_requirements
from .metrics import Metric
from .params import ParameterError, ParamSchema, bounds_of, param_table
from .registry import Registry, load_plugins
from .scheduler import EpisodeStreams, Schedule, run_episode
from .types import Action, Estimate, Participant, Prediction, TrialOutcome, Truth, World

__all__ = [
    "ConformanceError",
    "check_component",
    "checks",
    "parametrize_with_checks",
    "passive_checks",
    "run_checks",
]

# Methods whose outputs have a contract, per kind.
METHOD_OF_KIND = {
    "simulator": ("truth", "measure"),
    "estimator": ("update",),
    "predictor": ("predict",),
    "planner": ("plan",),
}
# Methods that take inputs a component must not change, per kind.
INPUTS_OF_KIND = {
    "simulator": ("step",),
    "estimator": ("update",),
    "predictor": ("observe", "predict"),
    "planner": ("plan",),
}


class ConformanceError(AssertionError):
    """A component broke its contract."""


@dataclass(frozen=True)
class Check:
    """One named check of one class (with its parameters); call it to run it.

    ``expected_failure`` is the reason given when the check is declared to fail.
    """

    name: str
    cls: type
    run: Callable[[], None]
    params: Mapping[str, Any] | None = None
    expected_failure: str = ""

    def __call__(self) -> None:
        self.run()

    def __repr__(self) -> str:
        given = ",".join(f"{k}={v!r}" for k, v in (self.params or {}).items())
        return (
            f"{self.cls.__name__}({given})-{self.name}"
            if given
            else (f"{self.cls.__name__}-{self.name}")
        )


Item = Any  # a class, a configured instance, (class, params) or (class, params, failures)


def _item(item: Item, params: Mapping[str, Any] | None) -> tuple[type, dict, dict[str, str]]:
    """Class, parameters and expected failures of one item."""
    failures: dict[str, str] = {}
    if isinstance(item, tuple):
        cls, given, *rest = item
        failures = dict(rest[0]) if rest else {}
        return cls, dict(given or {}), failures
    if isinstance(item, type):
        return item, dict(params or {}), failures
    if isinstance(getattr(item, "params", None), ParamSchema):  # a configured instance
        return type(item), item.params.model_dump(), failures
    raise TypeError(f"not a component or metric class, instance or (class, params): {item!r}")


def checks(
    item: Item,
    *,
    partners: Mapping[str, type | tuple[type, Mapping[str, Any]]] | None = None,
    params: Mapping[str, Any] | None = None,
    registry: Registry | None = None,
    max_time: float = 3.0,
    expected_failures: Mapping[str, str] | None = None,
) -> list[Check]:
    """The checks of one component or metric (class, instance or ``(class, params)``).

    Parameters
    ----------
    item : type, instance or tuple
        What to check; a tuple may add ``{check_name: reason}`` expected failures.
    partners : Mapping, optional
        Classes (or ``(class, params)``) for the other kinds of the test episodes.
    params : Mapping, optional
        Parameters to construct a class item with (default: its defaults).
    registry : Registry, optional
        Where to find automatic partners (default: every installed plugin).
    max_time : float
        Length of the test episodes in simulated seconds.
    expected_failures : Mapping[str, str], optional
        Checks declared to fail, with the reason (for every item).
    """
    cls, given, failures = _item(item, params)
    failures = {**dict(expected_failures or {}), **failures}
    harness = _Harness(cls, given, partners, registry, max_time)
    common = [
        ("check_declarations", harness.check_declarations),
        ("check_defaults_construct", harness.check_defaults_construct),
        ("check_invalid_params_rejected", harness.check_invalid_params_rejected),
        ("check_params_round_trip", harness.check_params_round_trip),
    ]
    if isinstance(cls, type) and issubclass(cls, Metric):
        tests = [
            *common,
            ("check_metric_values", harness.check_metric_values),
            ("check_metric_deterministic", harness.check_metric_deterministic),
            ("check_no_input_mutation", harness.check_metric_no_mutation),
            ("check_picklable", harness.check_metric_picklable),
        ]
    else:
        tests = [
            *common,
            ("check_outputs_honour_contract", harness.check_outputs),
            ("check_reset_deterministic", harness.check_deterministic),
            ("check_no_input_mutation", harness.check_no_input_mutation),
            ("check_picklable", harness.check_picklable),
        ]
        if getattr(cls, "kind", None) == "simulator":
            tests.append(("check_seed_changes_episode", harness.check_seed_changes_episode))
        if getattr(cls, "learns", False):
            tests.append(("check_learning", harness.check_learning))
    unknown = sorted(set(failures) - {name for name, _ in tests})
    if unknown:
        raise ValueError(f"expected_failures names unknown checks: {unknown}")
    return [Check(name, cls, fn, given or None, failures.get(name, "")) for name, fn in tests]


def check_component(item: Item, **kwargs: Any) -> None:
    """Run every check of ``item``; raise :class:`ConformanceError` at the first failure.

    A check declared as an expected failure must fail (else that is an error too).
    """
    for check in checks(item, **kwargs):
        _run_one(check)


def _run_one(check: Check) -> None:
    if not check.expected_failure:
        check()
        return
    try:
        check()
    except ConformanceError:
        return
    raise ConformanceError(
        f"{check!r} is declared to fail ({check.expected_failure}) but passes; "
        "remove it from expected_failures"
    )


def parametrize_with_checks(items: Iterable[Item], **kwargs: Any) -> Any:
    """A ``pytest.mark.parametrize("check", ...)`` over every check of every item.

    Expected failures become strict ``xfail`` marks with their reason.
    """
    import pytest

    all_checks = [c for item in items for c in checks(item, **kwargs)]
    params = [
        pytest.param(
            c,
            id=repr(c),
            marks=[
                pytest.mark.xfail(strict=True, reason=c.expected_failure, raises=ConformanceError)
            ]
            if c.expected_failure
            else [],
        )
        for c in all_checks
    ]
    return pytest.mark.parametrize("check", params)


def run_checks(items: Iterable[Item], *, out: TextIO | None = None, **kwargs: Any) -> bool:
    """Run every check of every item, printing one line per check; True when all pass.

    This is what ``hristudy check NAME...`` runs (no pytest needed).
    """
    out = out or sys.stdout
    ok = True
    for item in items:
        for check in checks(item, **kwargs):
            try:
                _run_one(check)
            except ConformanceError as exc:
                ok = False
                out.write(f"FAIL {check!r}: {exc}\n")
            else:
                note = (
                    f" (expected failure: {check.expected_failure})"
                    if (check.expected_failure)
                    else ""
                )
                out.write(f"ok   {check!r}{note}\n")
    return ok


@contextlib.contextmanager
def passive_checks(objects: Mapping[str, Any], when: bool = True) -> Iterator[None]:
    """Check the outputs of the components in ``objects`` against their contract while
    inside the block (a session wraps its first episode in it): the first
    :data:`PASSIVE_CALLS` calls of each method.

    A broken output raises :class:`ConformanceError` naming the component and the rule.
    Only output rules are checked (cheap); the full kit checks much more.
    """
    if not when:
        yield
        return
    wrapped = []
    for kind, target in objects.items():
        if target is None:
            continue
        methods = METHOD_OF_KIND[kind] + (("reset",) if kind == "simulator" else ())
        for method in methods:
            _guard(target, method, objects)
            wrapped.append((target, method))
    try:
        yield
    finally:
        for target, method in wrapped:  # back to the class's methods
            with contextlib.suppress(AttributeError):
                delattr(target, method)


# Calls of each method checked per session (as Gymnasium's passive checker looks at the
# first calls only): cheap, and a component that breaks a rule usually does so at once.
PASSIVE_CALLS = 25


def _guard(target: Any, method: str, objects: Mapping[str, Any]) -> None:
    original = getattr(target, method)
    own = method in vars(target)  # an instance attribute was there before the guard
    cls = type(target)
    left = PASSIVE_CALLS

    def guarded(*args: Any, **kwargs: Any) -> Any:
        nonlocal left
        result = original(*args, **kwargs)
        if left > 0:  # the scheduler may hold this wrapper: it then only passes through
            left -= 1
            problem = _contract_problem(cls, method, (args, kwargs), result, objects)
            if problem:
                raise _fail(cls, f"breaks the contract rule of {method}(): {method}() {problem}")
            if left == 0 and vars(target).get(method) is guarded:
                # checks done: step out of the way (the scheduler looks methods up again
                # at control steps, so the rest of the episode calls the method directly)
                if own:
                    setattr(target, method, original)
                else:
                    delattr(target, method)
        return result

    setattr(target, method, guarded)


def _fail(cls: type, message: str) -> ConformanceError:
    return ConformanceError(f"{cls.__module__}.{cls.__qualname__}: {message}")


class _Harness:
    def __init__(
        self,
        cls: type[Component],
        params: dict[str, Any],
        partners: Mapping[str, Any] | None,
        registry: Registry | None,
        max_time: float,
    ) -> None:
        self.cls = cls
        self.params = params
        self._partners = partners
        self._registry = registry
        self.max_time = max_time

    # -- declarations and parameters ---------------------------------------------------

    def check_declarations(self) -> None:
        cls = self.cls
        if isinstance(cls, type) and issubclass(cls, Metric):
            self._metric_declarations()
            return
        if getattr(cls, "kind", None) not in KINDS:
            raise _fail(cls, f"kind must be one of {KINDS}, got {getattr(cls, 'kind', None)!r}")
        if not isinstance(getattr(cls, "name", None), str) or not cls.name:
            raise _fail(cls, "needs a non-empty string 'name'")
        if not (isinstance(cls.Params, type) and issubclass(cls.Params, ParamSchema)):
            raise _fail(cls, "Params must subclass hristudy.core.params.ParamSchema")
        for attr in ("provides", "requires"):
            value = getattr(cls, attr)
            if not isinstance(value, frozenset):
                raise _fail(cls, f"{attr} must be a frozenset, got {type(value).__name__}")
            for cap in value:
                family = cap.split(":", 1)[0]
                if family not in PROVIDER_OF_FAMILY or ":" not in cap:
                    raise _fail(
                        cls,
                        f"{attr} has {cap!r}: capabilities are 'family:what' "
                        f"with family in {sorted(PROVIDER_OF_FAMILY)}",
                    )
        for row in param_table(cls.Params):
            if not row["doc"]:
                raise _fail(cls, f"parameter {row['name']!r} has no doc")

    def _metric_declarations(self) -> None:
        cls = self.cls
        if not isinstance(getattr(cls, "name", None), str) or not cls.name:
            raise _fail(cls, "needs a non-empty string 'name'")
        if not cls.doc:
            raise _fail(cls, "needs a one-line 'doc' (shown by hristudy plugins)")
        if not (isinstance(cls.Params, type) and issubclass(cls.Params, ParamSchema)):
            raise _fail(cls, "Params must subclass hristudy.core.params.ParamSchema")
        for row in param_table(cls.Params):
            if not row["doc"]:
                raise _fail(cls, f"parameter {row['name']!r} has no doc")

    def check_defaults_construct(self) -> None:
        try:
            obj = self.cls(**self.params)
        except Exception as exc:
            raise _fail(self.cls, f"cannot be constructed with {self.params}: {exc!r}") from exc
        if not isinstance(obj.params, self.cls.Params):
            raise _fail(self.cls, "__init__ must call super().__init__(**params)")

    def check_invalid_params_rejected(self) -> None:
        cls = self.cls
        bogus = "definitely_not_a_parameter"
        self._expect_rejected({bogus: 1}, bogus)
        for name, info in cls.Params.model_fields.items():
            for key, bound in bounds_of(info).items():
                offset = 1 if isinstance(bound, int) else abs(bound) * 0.5 + 1.0
                bad = bound - offset if key in ("ge", "gt") else bound + offset
                if key == "gt" or key == "lt":
                    bad = bound
                self._expect_rejected({name: bad}, name)
            if info.annotation in (int, float):
                self._expect_rejected({name: {"not": "a number"}}, name)

    def check_params_round_trip(self) -> None:
        """Validated parameters, as stored in a run's resolved.json, must validate again."""
        first = self.cls.validate_params(self.params).model_dump(mode="json")
        try:
            again = self.cls.validate_params(first).model_dump(mode="json")
        except ParameterError as exc:
            raise _fail(self.cls, f"its validated parameters do not validate again: {exc}") from exc
        if again != first:
            raise _fail(self.cls, f"parameters change on a second validation: {first} -> {again}")

    def _expect_rejected(self, params: dict[str, Any], name: str) -> None:
        try:
            self.cls.validate_params({**self.params, **params})
        except ParameterError as exc:
            if name not in str(exc):
                raise _fail(self.cls, f"error for {params} does not name {name!r}: {exc}") from exc
            return
        raise _fail(self.cls, f"accepted invalid parameters {params}")

    # -- episodes ----------------------------------------------------------------------

    def _partner_classes(self) -> dict[str, tuple[type, dict[str, Any]]]:
        chosen: dict[str, tuple[type, dict[str, Any]]] = {}
        for kind, value in (self._partners or {}).items():
            chosen[kind] = value if isinstance(value, tuple) else (value, {})
        chosen[self.cls.kind] = (self.cls, self.params)
        missing = [k for k in KINDS if k not in chosen]
        if missing:
            registry = self._registry or load_plugins().registry
            found = _first_fit({k: c for k, (c, _) in chosen.items()}, missing, registry)
            if found is None:
                raise _fail(
                    self.cls,
                    f"no combination of installed {', '.join(missing)} components fits it; "
                    "pass partners={kind: class}",
                )
            chosen |= {k: (c, {}) for k, c in found.items()}
        problems = unmet_requirements({k: c for k, (c, _) in chosen.items()})
        if problems:
            raise _fail(self.cls, "partners do not fit: " + "; ".join(problems))
        return chosen

    def _episode(
        self, objects: Mapping[str, Any], seed: int = 0, sim_seed: int | None = None
    ) -> Any:
        sim = objects["simulator"]
        schedule = Schedule(
            sensor_rate=min(20.0, 1 / sim.dt),
            control_rate=min(4.0, 1 / sim.dt),
            dropout=0.1,
            max_time=self.max_time,
        )
        # world and sensor streams first (as a session's), the others after
        seeds = [sim_seed if sim_seed is not None and i < 2 else seed for i in range(6)]
        streams = EpisodeStreams(*(np.random.default_rng([s, i]) for i, s in enumerate(seeds)))
        return run_episode(
            sim,
            objects.get("estimator"),
            objects.get("predictor"),
            objects["planner"],
            schedule,
            Participant(id=0, traits=_default_traits(sim)),
            streams,
        )

    def _build(self) -> dict[str, Any]:
        return {k: c(**p) for k, (c, p) in self._partner_classes().items()}

    def _recorded(
        self, objects: Mapping[str, Any], seed: int = 0, sim_seed: int | None = None
    ) -> list[tuple[str, Any]]:
        calls: list[tuple[str, Any]] = []
        target = objects[self.cls.kind]
        methods = (*METHOD_OF_KIND[self.cls.kind], "reset")
        for method in methods:
            _record_calls(target, method, calls)
        try:
            self._episode(objects, seed, sim_seed)
        finally:
            for method in methods:  # back to the class's methods (instances stay picklable)
                delattr(target, method)
        return calls

    def check_outputs(self) -> None:
        objects = self._build()
        calls = self._recorded(objects)
        if not calls:
            raise _fail(self.cls, "was never called in a test episode")
        for method, (args, result) in calls:
            problem = _contract_problem(self.cls, method, args, result, objects)
            if problem:
                raise _fail(self.cls, f"{method}() {problem}")

    def check_deterministic(self) -> None:
        objects = self._build()
        first = self._recorded(objects, seed=3)
        second = self._recorded(objects, seed=3)
        if not _same(first, second):
            raise _fail(self.cls, "two episodes with the same seeds after reset differ")

    def check_no_input_mutation(self) -> None:
        objects = self._build()
        target = objects[self.cls.kind]
        for method in INPUTS_OF_KIND[self.cls.kind]:
            original = getattr(target, method)

            def guarded(*args: Any, _original: Callable = original, _name: str = method) -> Any:
                before = copy.deepcopy(args)
                result = _original(*args)
                if not _same(list(before), list(args)):
                    raise _fail(self.cls, f"{_name}() mutated its input")
                return result

            setattr(target, method, guarded)
        self._episode(objects)

    def check_seed_changes_episode(self) -> None:
        """A simulator must draw its world and noise from the rngs it is given (Gymnasium's
        seeding check: a different seed gives a different episode)."""
        objects = self._build()
        outputs = [  # only the simulator's own streams differ
            [
                r
                for m, (_, r) in self._recorded(objects, seed=3, sim_seed=s)
                if m in ("truth", "measure")
            ]
            for s in (3, 4)
        ]
        if _same(*outputs):
            raise _fail(
                self.cls,
                "episodes with different seeds are identical: draw the world from rng and "
                "the sensor noise from sensor_rng (given to reset)",
            )

    def check_learning(self) -> None:
        """learn() reports numbers (NaN for undefined, never infinite), export() numeric
        arrays, and learned state changes only in learn(): after learning, two episodes with
        the same seeds are the same."""
        objects = self._build()
        target = objects[self.cls.kind]
        record = self._episode(objects, seed=3)
        outcome = TrialOutcome(trial=0, metrics=self._metric_values(record), record=record)
        try:
            reported = target.learn(outcome)
        except Exception as exc:
            raise _fail(
                self.cls,
                f"learn() raised {type(exc).__name__}: {exc} (outcome metrics: "
                f"{', '.join(sorted(outcome.metrics)) or 'none'})",
            ) from exc
        if reported is not None:
            if not isinstance(reported, Mapping):
                raise _fail(self.cls, f"learn() must return a mapping or None, got {reported!r}")
            bad = {
                k: v
                for k, v in reported.items()
                if not isinstance(k, str)
                or isinstance(v, bool)
                or not isinstance(v, int | float | np.floating | np.integer)
                or math.isinf(float(v))
            }
            if bad:
                raise _fail(
                    self.cls,
                    f"learn() must report numbers by name (NaN when undefined, never "
                    f"infinite), got {bad}",
                )
        for name, value in (target.export() or {}).items():
            array = np.asarray(value)
            if array.dtype.kind not in "fiub":
                raise _fail(self.cls, f"export() gives {name!r} as {array.dtype}: export numbers")
        first = self._recorded(objects, seed=4)
        second = self._recorded(objects, seed=4)
        if not _same(first, second):
            raise _fail(
                self.cls,
                "reset() changed its behaviour after learning: learned state may change "
                "only in learn()",
            )

    def _metric_values(self, record: Any) -> dict[str, float]:
        """Values of every installed metric that computes on ``record`` (for outcomes)."""
        registry = self._registry or load_plugins().registry
        values: dict[str, float] = {}
        for _, cls in registry.items("metric"):
            try:
                values |= {k: float(v) for k, v in cls().compute(record).items()}
            except Exception:  # a metric that does not fit this episode
                continue
        return values

    # -- metrics -----------------------------------------------------------------------

    def _metric_record(self) -> Any:
        chosen = {
            k: v if isinstance(v, tuple) else (v, {}) for k, v in (self._partners or {}).items()
        }
        missing = [k for k in KINDS if k not in chosen]
        if missing:
            registry = self._registry or load_plugins().registry
            found = _first_fit(
                {k: c for k, (c, _) in chosen.items()}, missing, registry, prefer=self.cls
            )
            if found is None:
                raise _fail(self.cls, "no installed components make an episode; pass partners")
            chosen |= {k: (c, {}) for k, c in found.items()}
        objects = {k: c(**p) for k, (c, p) in chosen.items()}
        return self._episode(objects, seed=0)

    def check_metric_values(self) -> None:
        metric = self.cls(**self.params)
        record = self._metric_record()
        values = metric.compute(record)
        if not isinstance(values, Mapping) or not values:
            raise _fail(self.cls, f"compute() must return a non-empty mapping, got {values!r}")
        for column, value in values.items():
            if not isinstance(column, str) or not column:
                raise _fail(self.cls, f"compute() column names must be strings, got {column!r}")
            if isinstance(value, bool) or not isinstance(
                value, int | float | np.floating | np.integer
            ):
                raise _fail(self.cls, f"compute() gives {column!r} = {value!r}: not a number")
            if math.isinf(float(value)):
                raise _fail(self.cls, f"compute() gives {column!r} = {value}: use NaN if undefined")
        for key, samples in metric.series(record).items():
            array = np.asarray(samples)
            if array.shape[:1] != record.t.shape or array.dtype.kind not in "fiub":
                raise _fail(
                    self.cls,
                    f"series() {key!r} must be numbers with one row per step "
                    f"({record.t.shape[0]}), got {array.dtype} {array.shape}",
                )

    def check_metric_deterministic(self) -> None:
        record = self._metric_record()
        first = self.cls(**self.params).compute(record)
        metric = self.cls(**self.params)
        if not _same(dict(first), dict(metric.compute(record))) or not _same(
            dict(first), dict(metric.compute(record))
        ):
            raise _fail(self.cls, "compute() on the same record gives different values")

    def check_metric_no_mutation(self) -> None:
        record = self._metric_record()
        before = copy.deepcopy(record)
        metric = self.cls(**self.params)
        metric.compute(record)
        metric.series(record)
        if not _same(before, record):
            raise _fail(self.cls, "compute() or series() mutated the episode record")

    def check_metric_picklable(self) -> None:
        metric = self.cls(**self.params)
        clone = self._roundtrip(metric, "")
        record = self._metric_record()
        if not _same(dict(metric.compute(record)), dict(clone.compute(record))):
            raise _fail(self.cls, "a pickled copy computes different values")

    def check_picklable(self) -> None:
        objects = self._build()
        target = objects[self.cls.kind]
        fresh = self._roundtrip(target, "before an episode")
        expected = self._recorded(objects, seed=5)
        used = self._roundtrip(target, "after an episode")
        for clone, label in ((fresh, "before"), (used, "after")):
            again = self._recorded({**objects, self.cls.kind: clone}, seed=5)
            if not _same(expected, again):
                raise _fail(self.cls, f"a copy pickled {label} an episode behaves differently")

    def _roundtrip(self, target: Any, when: str) -> Any:
        try:
            return pickle.loads(pickle.dumps(target))
        except Exception as exc:
            raise _fail(self.cls, f"cannot be pickled {when}: {exc!r}") from exc


def _kinship(a: type, b: type) -> int:
    """How many leading module-path parts ``a`` shares with ``b`` or a base class of ``b``
    (a partner of the same plugin family ranks first)."""

    def shared(x: str, y: str) -> int:
        px, py = x.split("."), y.split(".")
        unequal = (i for i, (p, q) in enumerate(zip(px, py, strict=False)) if p != q)
        return next(unequal, min(len(px), len(py)))

    return max(shared(a.__module__, base.__module__) for base in b.__mro__ if base is not object)


def _first_fit(
    chosen: Mapping[str, type],
    missing: list[str],
    registry: Registry,
    prefer: type | None = None,
) -> dict[str, type] | None:
    """The first registered partners (estimator and predictor optional) that fit.

    Candidates from the same plugin family as the classes already chosen come first (a toy
    metric gets the toy world, an arm predictor the arm simulator), then registry order.
    """
    given = [*chosen.values(), *([prefer] if prefer is not None else [])]
    options = []
    for kind in missing:
        candidates: list[type | None] = [cls for _, cls in registry.items(kind)]
        if given:
            candidates.sort(key=lambda c: -max(_kinship(c, g) for g in given))
        if kind in ("estimator", "predictor"):
            candidates.append(None)
        options.append(candidates)
    for combo in itertools.product(*options):
        trial = dict(chosen) | {k: c for k, c in zip(missing, combo, strict=True) if c}
        if "predictor" in trial and "estimator" not in trial:
            continue
        if not unmet_requirements(trial):
            return {k: c for k, c in trial.items() if k in missing}
    return None


def _default_traits(sim: Any) -> dict[str, Any]:
    from .study.participants import sample_trait
    from .study.schema import ParticipantsSpec

    dists = {name: dict(t.dist) for name, t in type(sim).traits.items() if t.dist}
    parsed = ParticipantsSpec.model_validate({"count": 1, "traits": dists}).traits
    return {k: sample_trait(v, np.random.default_rng(0)) for k, v in parsed.items()}


def _record_calls(target: Any, method: str, calls: list) -> None:
    original = getattr(type(target), method)

    def recorder(*args: Any, **kwargs: Any) -> Any:
        result = original(target, *args, **kwargs)
        calls.append((method, (copy.deepcopy((args, _plain(kwargs))), copy.deepcopy(result))))
        return result

    setattr(target, method, recorder)


def _plain(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    # rng arguments are compared by their state, not identity
    return {
        k: (v.bit_generator.state if isinstance(v, np.random.Generator) else v)
        for k, v in kwargs.items()
    }


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        )
    if is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(
            _same(getattr(a, f.name), getattr(b, f.name)) for f in fields(a)
        )
    if isinstance(a, Mapping):
        return isinstance(b, Mapping) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return (
            isinstance(b, (list, tuple))
            and len(a) == len(b)
            and all(_same(x, y) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (np.isnan(a) and np.isnan(b))
    return a == b


def _finite(x: Any) -> bool:
    return isinstance(x, np.ndarray) and x.dtype.kind in "fiub" and bool(np.all(np.isfinite(x)))


def _psd(cov: Any, n: int) -> str:
    if not isinstance(cov, np.ndarray) or cov.shape[-2:] != (n, n) or not _finite(cov):
        return f"covariance must be a finite array (..., {n}, {n})"
    magnitude = np.abs(cov)
    tol = 1e-9 * max(1.0, float(magnitude.max()))
    # np.allclose(cov, cov^T, atol=tol) on finite values, without its wrapper's overhead
    # (these checks run on every session's first calls): |a - b| <= atol + rtol |b|
    if not (np.abs(cov - cov.swapaxes(-1, -2)) <= tol + 1e-5 * magnitude.swapaxes(-1, -2)).all():
        return "covariance is not symmetric"
    if np.linalg.eigvalsh(cov).min() < -tol:
        return "covariance is not positive semi-definite"
    return ""


def _probs(p: Any, n: int | None, what: str) -> str:
    if not isinstance(p, np.ndarray) or p.ndim != 1 or (n is not None and p.shape[0] != n):
        return f"{what} must be a 1-D array" + (f" of {n}" if n is not None else "")
    if not _finite(p) or p.min() < 0 or abs(p.sum() - 1) > 1e-6:
        return f"{what} must be non-negative and sum to 1, got {p}"
    return ""


def _contract_problem(
    cls: type, method: str, args: Any, result: Any, objects: Mapping[str, Any]
) -> str:
    positional = args[0]
    if method == "reset":
        if cls.kind == "simulator" and not isinstance(result, World):
            return f"must return a World, got {type(result).__name__}"
        return ""
    if method == "truth":
        if not isinstance(result, Truth) or not (_finite(result.human) and _finite(result.robot)):
            return "must return a Truth with finite human and robot arrays"
        return ""
    if method == "measure":
        if result is None:  # a reading lost by the sensor itself
            return ""
        return (
            "" if _finite(result) and result.ndim == 1 else "must return a finite 1-D array or None"
        )
    if method == "update":
        if not isinstance(result, Estimate):
            return f"must return an Estimate, got {type(result).__name__}"
        obs = positional[0]
        if result.t != obs.t:
            return f"estimate time {result.t} differs from the observation's {obs.t}"
        if not _finite(result.mean) or result.mean.ndim != 1:
            return "estimate mean must be a finite 1-D array"
        n = result.mean.shape[0]
        problem = _psd(result.cov, n)
        if not problem and result.labels and len(result.labels) != n:
            problem = f"labels {result.labels} do not match the state size {n}"
        if not problem and result.mode_probs is not None:
            problem = _probs(result.mode_probs, len(result.mode_names) or None, "mode_probs")
        return problem
    if method == "predict":
        if not isinstance(result, Prediction) or not result.dt > 0:
            return "must return a Prediction with dt > 0"
        provides = cls.provides
        if "prediction:mean" in provides:
            if not _finite(result.mean) or result.mean.ndim != 2:
                return "declares prediction:mean but mean is not a finite (H, d) array"
            if "prediction:cov" in provides:
                h, d = result.mean.shape
                if result.cov is None or result.cov.shape != (h, d, d):
                    return f"declares prediction:cov but cov is not ({h}, {d}, {d})"
                problem = _psd(result.cov, d)
                if problem:
                    return problem
        if "prediction:goal_probs" in provides:
            return _probs(result.goal_probs, None, "goal_probs")
        return ""
    if method == "plan":
        if not isinstance(result, Action) or not _finite(result.u) or result.u.ndim != 1:
            return "must return an Action with a finite 1-D u"
        bad = [k for k, v in result.info.items() if not isinstance(v, (int, float))]
        return f"info values must be numbers: {bad}" if bad else ""
    return ""
