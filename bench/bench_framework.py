"""Framework overhead and session throughput.

1. One episode through the scheduler beside the same component calls in a hand-written
   loop (no recording, no rate bookkeeping): prints both times and the overhead ratio
   (goal: <= 10 %).
2. Sessions of about 10 ms run with 1 and 2 local workers: prints sessions per second and
   the speed-up (goal: >= 1.8x on 2 cores).

Uses the toy components of ``tests/thirdparty/hristudy-toy`` (installed by ``./dev test``).
Run: ``.venv/bin/python bench/bench_framework.py``.
"""

from __future__ import annotations

import time

import numpy as np
from hristudy_toy.plugin import Follow, ToyExtrapolate, ToyKalman, Walker

from hristudy.core.executor import ExecutorConfig, PluginConfig, execute
from hristudy.core.registry import load_plugins
from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.study.resolve import resolve_study
from hristudy.core.types import Observation, Participant

SCHEDULE = Schedule(sensor_rate=20.0, control_rate=20.0, max_time=60.0)
PARTICIPANT = Participant(0, {"speed": 1.0, "noise": 0.1})


def _parts():
    return Walker(length=1000.0), ToyKalman(), ToyExtrapolate(), Follow()


def _streams():
    return EpisodeStreams(*(np.random.default_rng([1, i]) for i in range(6)))


def scheduled() -> None:
    sim, est, pred, plan = _parts()
    run_episode(sim, est, pred, plan, SCHEDULE, PARTICIPANT, _streams())


def hand_written() -> None:
    """The same calls, in the same order, with every rate equal to the step rate."""
    sim, est, pred, plan = _parts()
    streams = _streams()
    world = sim.reset(rng=streams.world, sensor_rng=streams.sensor, participant=PARTICIPANT)
    for c, rng in ((est, streams.estimator), (pred, streams.predictor), (plan, streams.planner)):
        c.reset(rng=rng, participant=PARTICIPANT, world=world)
    truth = sim.truth()
    for i in range(int(SCHEDULE.max_time / sim.dt)):
        t = i * sim.dt
        estimate = est.update(Observation(t, sim.measure()))
        prediction = pred.predict(estimate, t)
        sim.step(plan.plan(t, truth.robot, prediction, estimate))
        truth = sim.truth()


def best_of(fn, repeats: int = 7) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


STUDY = """
[study]
name = "throughput"
seed = 3
[world]
name = "toy-walker"
length = {length}
[schedule]
sensor_rate = 20.0
control_rate = 20.0
max_time = 1000.0
[conditions.a]
estimator = "toy-kf"
predictor = "toy-cv"
planner = "toy-follow"
[participants]
count = {count}
"""


def throughput(count: int = 400) -> None:
    plugins = load_plugins()
    length = 1.0  # about 20 steps at 1 m/s: tune so a session takes ~10 ms
    plan = resolve_study(STUDY.format(length=length, count=count), plugins=plugins)
    start = time.perf_counter()
    for _ in execute(plan.sessions[:20], plugins, PluginConfig(), ExecutorConfig(workers=1)):
        pass
    per_session = (time.perf_counter() - start) / 20
    length *= 0.010 / per_session
    plan = resolve_study(STUDY.format(length=length, count=count), plugins=plugins)
    rates = {}
    for workers in (1, 2):
        start = time.perf_counter()
        n = sum(
            1
            for _ in execute(
                plan.sessions, plugins, PluginConfig(), ExecutorConfig(workers=workers)
            )
        )
        rates[workers] = n / (time.perf_counter() - start)
    ms = 1000 / rates[1]
    print(
        f"sessions of {ms:.1f} ms: 1 worker {rates[1]:.0f}/s, 2 workers {rates[2]:.0f}/s, "
        f"speed-up {rates[2] / rates[1]:.2f}x (goal >= 1.8x)"
    )


def main() -> None:
    ours, anchor = best_of(scheduled), best_of(hand_written)
    steps = int(SCHEDULE.max_time / Walker().dt)
    print(
        f"episode of {steps} steps: scheduler {ours * 1e3:.1f} ms, hand-written loop "
        f"{anchor * 1e3:.1f} ms, overhead {100 * (ours / anchor - 1):+.1f} % (goal <= 10 %)"
    )
    throughput()


if __name__ == "__main__":
    main()
