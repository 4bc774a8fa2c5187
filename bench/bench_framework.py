"""Framework overhead and session throughput.

1. One episode through the scheduler beside the same component calls in a hand-written
   loop (no recording, no rate bookkeeping): prints both times and the overhead ratio
   (goal: <= 10 %), for cheap toy components (the worst case) and for the accompany
   study's shipped components.
2. Sessions of about 10 ms run with 1 and 2 local workers: prints sessions per second and
   the speed-up (goal: >= 1.8x on 2 cores).

Uses the toy components of ``tests/thirdparty/hristudy-toy`` (installed by ``./dev test``).
Run: ``.venv/bin/python bench/bench_framework.py``.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from hristudy_toy.plugin import Follow, ToyExtrapolate, ToyKalman, Walker

from hristudy.core.executor import ExecutorConfig, PluginConfig, execute
from hristudy.core.registry import load_plugins
from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.study.resolve import resolve_study
from hristudy.core.types import Observation, Participant
from hristudy.plugins.estimators import IMMEstimator
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc.greedy import GreedyPlanner
from hristudy.plugins.predictors import IMMPredictor

PARTICIPANT = Participant(0, {"speed": 1.0, "noise": 0.1, "walking_speed": 1.5})


def toy_parts() -> tuple:
    """Cheap toy components (about 50 us a step): the framework's worst case."""
    return Walker(length=1000.0), ToyKalman(), ToyExtrapolate(), Follow()


def shipped_parts() -> tuple:
    """The accompany study's components: field (pymunk), IMM, IMM prediction, greedy."""
    return FieldSimulator(), IMMEstimator(), IMMPredictor(), GreedyPlanner()


CASES = {
    # name: (components, schedule); sensor at the step rate, as the hand loop assumes
    "toy, control every step": (toy_parts, Schedule(20.0, 20.0, max_time=60.0)),
    "accompany (field, imm, imm, greedy), control at 2 Hz": (
        shipped_parts,
        Schedule(20.0, 2.0, max_time=60.0),
    ),
}


def _streams() -> EpisodeStreams:
    return EpisodeStreams(*(np.random.default_rng([1, i]) for i in range(6)))


def scheduled(parts, schedule: Schedule) -> None:
    sim, est, pred, plan = parts()
    run_episode(sim, est, pred, plan, schedule, PARTICIPANT, _streams())


def hand_written(parts, schedule: Schedule) -> None:
    """The same calls in the same order: a reading every step, control every k steps."""
    sim, est, pred, plan = parts()
    streams = _streams()
    world = sim.reset(rng=streams.world, sensor_rng=streams.sensor, participant=PARTICIPANT)
    for c, rng in ((est, streams.estimator), (pred, streams.predictor), (plan, streams.planner)):
        c.reset(rng=rng, participant=PARTICIPANT, world=world)
    every = round(schedule.sensor_rate / schedule.control_rate)
    action = sim.idle_action()
    truth = sim.truth()
    for i in range(int(schedule.max_time / sim.dt)):
        t = i * sim.dt
        estimate = est.update(Observation(t, sim.measure()))
        if i % every == 0:
            action = plan.plan(t, truth.robot, pred.predict(estimate, t), estimate)
        sim.step(action)
        truth = sim.truth()
        if truth.done:
            break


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


def _session_ms(plugins, length: float) -> float:
    plan = resolve_study(STUDY.format(length=length, count=20), plugins=plugins)
    start = time.perf_counter()
    for _ in execute(plan.sessions, plugins, PluginConfig(), ExecutorConfig(workers=1)):
        pass
    return (time.perf_counter() - start) / 20 * 1e3


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def machine_speedup(tasks: int = 8, n: int = 2_000_000) -> float:
    """The anchor: speed-up of a pure-Python loop on a 2-process pool on this machine now."""
    start = time.perf_counter()
    for _ in range(tasks):
        _spin(n)
    one = time.perf_counter() - start
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [n] * 2))  # start the workers
        start = time.perf_counter()
        list(pool.map(_spin, [n] * tasks))
        two = time.perf_counter() - start
    return one / two


def throughput(count: int = 400, target_ms: float = 10.0) -> None:
    """Sessions per second with 1 and 2 workers, for sessions of about ``target_ms``."""
    plugins = load_plugins()
    length = 1.0
    for _ in range(3):  # calibrate the walk length (work per session) to the target time
        length *= target_ms / _session_ms(plugins, length)
    plan = resolve_study(STUDY.format(length=length, count=count), plugins=plugins)
    rates = {}
    for workers in (1, 2):
        start = time.perf_counter()
        executor = ExecutorConfig(workers=workers)
        n = sum(1 for _ in execute(plan.sessions, plugins, PluginConfig(), executor))
        rates[workers] = n / (time.perf_counter() - start)
    anchor = machine_speedup()
    print(
        f"{count} sessions of {1000 / rates[1]:.1f} ms: 1 worker {rates[1]:.0f}/s, "
        f"2 workers {rates[2]:.0f}/s, speed-up {rates[2] / rates[1]:.2f}x (goal >= 1.8x); "
        f"a pure-Python loop on 2 processes here and now: {anchor:.2f}x"
    )


def main() -> None:
    for name, (parts, schedule) in CASES.items():
        ours = best_of(lambda p=parts, s=schedule: scheduled(p, s))
        anchor = best_of(lambda p=parts, s=schedule: hand_written(p, s))
        print(
            f"{name}, {schedule.max_time:.0f} s episode: scheduler {ours * 1e3:.1f} ms, "
            f"hand-written loop {anchor * 1e3:.1f} ms, overhead "
            f"{100 * (ours / anchor - 1):+.1f} % (goal <= 10 %)"
        )
    throughput()


if __name__ == "__main__":
    main()
