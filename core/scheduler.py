"""The episode loop: simulator steps, sensor readings, estimator, predictor and planner.

Rates are parameters (:class:`Schedule`). Times are computed from integer step counts, so
there is no drift from adding ``dt`` repeatedly.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .components import Estimator, Planner, Predictor, Simulator
from .record import EpisodeRecord, Recorder
from .types import Estimate, Observation, Participant, Prediction, Timing, World

__all__ = ["EpisodeStreams", "Schedule", "run_episode"]

_EPS = 1e-9


@dataclass(frozen=True)
class Schedule:
    """Rates and sensor imperfections of an episode.

    Attributes
    ----------
    sensor_rate : float
        Sensor readings per second (at most the simulator step rate).
    control_rate : float
        Predictor and planner calls per second (at most the simulator step rate).
    dropout : float
        Probability that a reading is lost (the estimator then gets ``z=None``).
    latency : float
        Delay between taking a reading and delivering it to the estimator (s).
    max_time : float
        Episode time limit (s).
    """

    sensor_rate: float = 20.0
    control_rate: float = 2.0
    dropout: float = 0.0
    latency: float = 0.0
    max_time: float = 60.0

    def timing(self, step: float) -> Timing:
        """What components are told of this schedule for a simulator step ``step``."""
        return Timing(
            step=step,
            control_period=1.0 / self.control_rate,
            sensor_period=1.0 / self.sensor_rate,
            latency=self.latency,
        )

    def check(self, dt: float, where: str = "schedule") -> list[str]:
        """Problems of this schedule for a simulator step ``dt``."""
        problems = []
        for key in ("sensor_rate", "control_rate"):
            rate = getattr(self, key)
            if rate * dt > 1 + _EPS:
                problems.append(
                    f"{where}.{key}: must be <= the simulator step rate {1 / dt:g} Hz, got {rate:g}"
                )
        return problems


@dataclass(frozen=True)
class EpisodeStreams:
    """The random generators of one episode, one per consumer."""

    world: np.random.Generator
    sensor: np.random.Generator
    dropout: np.random.Generator
    estimator: np.random.Generator
    predictor: np.random.Generator
    planner: np.random.Generator


def run_episode(
    simulator: Simulator,
    estimator: Estimator | None,
    predictor: Predictor | None,
    planner: Planner,
    schedule: Schedule,
    participant: Participant,
    streams: EpisodeStreams,
    on_start: Callable[[World], object] | None = None,
) -> EpisodeRecord:
    """Run one episode and return its record.

    Order within a simulator step: record the truth; take a reading if one is due; deliver
    the readings whose latency has passed to the estimator (and the estimate to the
    predictor's ``observe``); if a control step is due, give the task state to the
    components that override ``observe_task``, then predict and plan; step the simulator
    with the current action. The world the other components are reset with carries the
    schedule (``World.timing``). Until the first prediction exists (when the condition has a
    predictor), the simulator's idle action is applied. ``on_start`` is called with the
    world once every component is reset. The components' methods are looked up at the start
    and again at every control step (a method replaced on an instance takes effect there).
    """
    world = simulator.reset(rng=streams.world, sensor_rng=streams.sensor, participant=participant)
    world = dataclasses.replace(world, timing=schedule.timing(simulator.dt))
    if estimator is not None:
        estimator.reset(rng=streams.estimator, participant=participant, world=world)
    if predictor is not None:
        predictor.reset(rng=streams.predictor, participant=participant, world=world)
    planner.reset(rng=streams.planner, participant=participant, world=world)
    if on_start is not None:
        on_start(world)

    dt = simulator.dt
    n_steps = int(np.floor(schedule.max_time / dt + _EPS))
    sensor_period = 1.0 / schedule.sensor_rate
    control_period = 1.0 / schedule.control_rate
    dropout = schedule.dropout
    latency = schedule.latency
    rec = Recorder(
        steps=n_steps + 1,
        readings=int(schedule.max_time * schedule.sensor_rate) + 2,
        controls=int(schedule.max_time * schedule.control_rate) + 2,
    )
    pending: deque[tuple[float, Observation]] = deque()
    action = simulator.idle_action()
    estimate: Estimate | None = None
    prediction: Prediction | None = None
    n_readings = n_controls = 0

    # Bound methods and lists in locals: this loop is the framework's hot path.
    # Predictor.observe is an optional hook: skip the call when it is not overridden.
    overridden = predictor is not None and type(predictor).observe is not Predictor.observe
    # observe_task is optional too: only components that override it are told the task.
    observers = [
        c
        for c, base in ((predictor, Predictor), (planner, Planner))
        if c is not None and type(c).observe_task is not base.observe_task
    ]

    def bind() -> tuple:
        """The components' methods, looked up again at every control step: a per-instance
        wrapper that removes itself (the passive contract checks) then stops costing."""
        return (
            simulator.measure,
            simulator.step,
            simulator.truth,
            estimator.update if estimator is not None else None,
            predictor.observe if overridden else None,
            predictor.predict if predictor is not None else None,
            planner.plan,
            [c.observe_task for c in observers],
        )

    measure, step, get_truth, update, observe, predict, plan, task_observers = bind()
    add_truth, add_reading, add_estimate = rec.add_truth, rec.add_reading, rec.add_estimate
    add_action, add_prediction = rec.add_action, rec.add_prediction
    dropout_rng = streams.dropout
    next_reading = next_control = 0.0

    truth = get_truth()
    for i in range(n_steps + 1):
        t = i * dt
        add_truth(truth)
        if truth.done or i == n_steps:
            break
        t_eps = t + _EPS
        if t_eps >= next_reading:
            n_readings += 1
            next_reading = n_readings * sensor_period
            z: np.ndarray | None = measure()
            if dropout and dropout_rng.random() < dropout:
                z = None
            pending.append((t + latency, Observation(t, z)))
        while pending and pending[0][0] <= t_eps:
            obs = pending.popleft()[1]
            add_reading(obs, t)
            if update is not None:
                estimate = update(obs)
                add_estimate(estimate)
                if observe is not None:
                    observe(estimate)
        if t_eps >= next_control:
            n_controls += 1
            next_control = n_controls * control_period
            if n_controls > 1:
                measure, step, get_truth, update, observe, predict, plan, task_observers = bind()
            for observe_task in task_observers:
                observe_task(truth.task)
            if predict is not None and estimate is not None:
                prediction = predict(estimate, t)
                add_prediction(prediction)
            if predict is None or prediction is not None:
                action = plan(t, truth.robot, prediction, estimate)
            add_action(t, action)
        step(action)
        truth = get_truth()
    return rec.finish(world, participant)
