"""Tests of the ``field`` simulator (plugins/field.py)."""

from __future__ import annotations

import math
import pickle
from typing import ClassVar

import numpy as np
import pytest

from hristudy.core.components import Planner
from hristudy.core.params import ParameterError
from hristudy.core.registry import Registry
from hristudy.core.study.schema import ParticipantsSpec
from hristudy.core.testing import parametrize_with_checks
from hristudy.core.types import Action, Participant
from hristudy.plugins import field
from hristudy.plugins.field import FieldSimulator

DESTS = np.array([[30, 20], [76.7, 10], [70, 43.3], [83.3, 76.7], [6.7, 86.7]])
CIRCLE = np.array([73.3, 13.3])
STILL = {"sway_amplitude": 0.0, "pause_duration": 0.0, "walking_speed": 1.5}


def _reset(sim, traits=None, seed=0):
    return sim.reset(
        rng=np.random.default_rng(seed),
        sensor_rng=np.random.default_rng(seed + 100),
        participant=Participant(0, traits=traits or {}),
    )


def _run(sim, controller=None, max_steps=100_000):
    """Step until done; returns the list of truths (the first is the reset state)."""
    truths = [sim.truth()]
    for _ in range(max_steps):
        if truths[-1].done:
            break
        u = controller(truths[-1]) if controller else np.zeros(2)
        sim.step(Action(np.asarray(u, dtype=float)))
        truths.append(sim.truth())
    return truths


@pytest.fixture(scope="module")
def episode():
    sim = FieldSimulator()
    world = _reset(sim, STILL)
    return world, _run(sim)


def test_world_and_initial_truth(episode):
    world, truths = episode
    assert world.robot_type == "unicycle" and world.dt == 0.05
    np.testing.assert_allclose(world.goals, DESTS)
    np.testing.assert_allclose(world.bounds, [[0, 100], [0, 100]])
    assert len(world.obstacles) == 4
    assert world.info["accel_bounds"] == (-3.0, 1.0)
    assert world.info["turn_rate_bounds"] == pytest.approx((-math.pi / 6, math.pi / 6))
    first = truths[0]
    np.testing.assert_allclose(first.human, [10, 3.33])
    np.testing.assert_allclose(first.robot, [6.67, 3.33, 0, 1])
    assert first.t == 0 and not first.collision
    assert FieldSimulator.provides == {
        "robot:unicycle",
        "measurement:position2d",
        "world:obstacles2d",
    }


def test_truth_is_consistent(episode):
    _, truths = episode
    t = np.array([tr.t for tr in truths])
    np.testing.assert_allclose(np.diff(t), 0.05, atol=1e-12)
    keys = set(truths[0].extra)
    assert all(set(tr.extra) == keys for tr in truths)
    assert {"human_velocity", "leg", "turning"} <= keys
    h = np.array([tr.human for tr in truths])
    v = np.array([tr.extra["human_velocity"] for tr in truths])
    fd = np.diff(h, axis=0) / 0.05
    mid = 0.5 * (v[1:] + v[:-1])
    err = np.linalg.norm(fd - mid, axis=1)
    # off the instants of the sharp turns the velocity is the derivative of the position
    assert np.mean(err < 1e-2) > 0.99
    speed = np.linalg.norm(v, axis=1)
    assert np.all(speed < 1.5 + 1e-9)
    assert np.median(speed) == pytest.approx(1.5)
    # robot: idle action keeps v = 1 and theta = 0 (eq. 5)
    r = np.array([tr.robot for tr in truths])
    np.testing.assert_allclose(r[:, 3], 1.0)
    np.testing.assert_allclose(r[:, 0], 6.67 + t * 1.0, atol=1e-9)


def test_human_visits_destinations_in_order(episode):
    _, truths = episode
    h = np.array([tr.human for tr in truths])
    t = np.array([tr.t for tr in truths])
    d = np.linalg.norm(h[:, None, :] - DESTS[None], axis=2)
    closest = d.argmin(axis=0)
    assert np.all(d.min(axis=0) < 0.3)  # destination 1 is passed on the 5 m arc (0.26 m off)
    assert np.all(np.diff(closest) > 0)
    leg = np.array([tr.extra["leg"] for tr in truths])
    assert leg[0] == 0 and leg[-1] == 4 and np.all(np.diff(leg) >= 0)
    assert set(np.unique(leg)) == {0, 1, 2, 3, 4}
    # 223.1 m of path at 1.5 m/s, no pauses
    assert truths[-1].done and not truths[-2].done
    assert 140 < t[-1] < 160
    length = np.sum(np.linalg.norm(np.diff(h, axis=0), axis=1))
    assert t[-1] == pytest.approx(length / 1.5, abs=0.1)
    np.testing.assert_allclose(h[-1], DESTS[-1], atol=1e-9)


def test_arc_around_circle_has_radius_5(episode):
    _, truths = episode
    h = np.array([tr.human for tr in truths])
    turning = np.array([tr.extra["turning"] for tr in truths])
    r = np.linalg.norm(h - CIRCLE, axis=1)
    on_arc = np.abs(r - 5.0) < 1e-9
    # the arc is about 10.6 m long (121 deg at 5 m) and walked at 1.5 m/s
    assert on_arc.sum() * 0.05 * 1.5 == pytest.approx(10.57, abs=0.1)
    assert np.all(turning[on_arc] == 1)
    assert r.min() >= 5.0 - 1e-9  # never closer: the human does not cut through


def test_turning_flag_marks_turns(episode):
    _, truths = episode
    t = np.array([tr.t for tr in truths])
    turning = np.array([tr.extra["turning"] for tr in truths]) > 0
    # arc (about 47-54 s) plus the window, and 2 s after each sharp turn
    assert turning[(t > 48) & (t < 53)].all()
    assert not turning[(t > 5) & (t < 15)].any()
    assert 0.05 < turning.mean() < 0.25


def test_pause_and_sway_traits():
    sim = FieldSimulator()
    _reset(sim, {**STILL, "pause_duration": 3.0})
    truths = _run(sim)
    assert truths[-1].t == pytest.approx(_run_length(STILL) + 3 * 3.0, abs=0.06)
    h = np.array([tr.human for tr in truths])
    stopped = np.linalg.norm(h - DESTS[0], axis=1) < 1e-9
    assert stopped.sum() * 0.05 == pytest.approx(3.0, abs=0.06)
    # sway: lateral offset on the first leg bounded by the amplitude, non-zero
    _reset(sim, {**STILL, "sway_amplitude": 0.05, "sway_frequency": 1.0})
    swayed = np.array([tr.human for tr in _run(sim, max_steps=300)])
    straight = np.array([tr.human for tr in truths[:301]])
    off = np.linalg.norm(swayed - straight, axis=1)
    assert 0.03 < off.max() <= 0.05 + 1e-9


def _run_length(traits):
    sim = FieldSimulator()
    _reset(sim, traits)
    return _run(sim)[-1].t


def _aimed_at_circle(**params):
    """A robot 13 m west of the small circle, heading east at 1 m/s."""
    params.setdefault("robot_start", [60.0, 13.3, 0.0, 1.0])
    return FieldSimulator(**params)


def test_robot_into_obstacle_stops_at_contact():
    sim = _aimed_at_circle()
    _reset(sim, STILL)
    truths = _run(sim, lambda tr: [1.0, 0.0], max_steps=600)
    x = np.array([tr.robot[0] for tr in truths])
    contact = np.array([tr.collision for tr in truths])
    c_obs = np.array([tr.extra["contact_obstacle"] for tr in truths])
    clearance = np.array([tr.extra["obstacle_clearance"] for tr in truths])
    surface = 73.3 - 3.33 - 0.3
    assert x.max() <= surface + 1e-6  # never inside
    assert clearance.min() >= -1e-9
    first = int(np.argmax(contact))
    assert contact[first:].all() and c_obs[first:].all()  # keeps pushing: stays in contact
    assert x[first] == pytest.approx(surface, abs=1e-4)
    assert truths[-1].robot[3] < 0.06  # speed reset to 0 at every push
    assert truths[-1].extra["contact_onsets"] == 1


def test_fast_robot_does_not_tunnel():
    # a 20 m step would jump clean over the 6.7 m wide circle
    sim = _aimed_at_circle(dt=0.5, robot_start=[58.0, 13.3, 0.0, 40.0])
    _reset(sim, STILL)
    sim.step(Action(np.zeros(2)))
    tr = sim.truth()
    assert tr.collision and tr.extra["contact_obstacle"] == 1
    assert tr.robot[0] == pytest.approx(73.3 - 3.33 - 0.3, abs=1e-4)
    assert tr.robot[3] == 0


def test_without_stop_every_overlap_is_reported():
    sim = _aimed_at_circle(stop_at_contact=False)
    _reset(sim, STILL)
    truths = _run(sim, max_steps=400)
    clearance = np.array([tr.extra["obstacle_clearance"] for tr in truths])
    contact = np.array([tr.collision for tr in truths])
    inside = clearance < -0.01
    assert inside.any()  # it drove through the circle ...
    assert contact[inside].all()  # ... and every step of it is a contact
    assert not contact[clearance > 0.02].any()
    assert truths[-1].extra["contact_onsets"] == 1


def test_robot_in_the_humans_way_is_reported():
    mid = [20.0, 11.665, 0.0, 0.0]  # halfway along the first leg, standing still
    sim = FieldSimulator(robot_start=mid)
    _reset(sim, STILL)
    truths = _run(sim, max_steps=400)
    d = np.array([np.linalg.norm(tr.human - tr.robot[:2]) for tr in truths])
    contact = np.array([tr.extra["contact_human"] for tr in truths]) > 0
    assert d.min() < 0.1  # the scripted human walks into the robot
    assert contact[d < 0.6].all() and not contact[d > 0.62].any()
    assert np.array([tr.collision for tr in truths])[d < 0.6].all()
    assert truths[-1].extra["contact_onsets"] == 1


@pytest.mark.parametrize("var", [2.0, 0.5])
def test_fix_noise_has_trait_variance(var):
    sim = FieldSimulator()
    _reset(sim, {"fix_noise_var": var})
    truth = sim.truth().human
    z = np.array([sim.measure() for _ in range(20_000)]) - truth
    np.testing.assert_allclose(z.mean(axis=0), 0, atol=5 * math.sqrt(var / 20_000))
    np.testing.assert_allclose(z.var(axis=0), var, rtol=0.05)


def test_action_bounds_are_enforced():
    sim = FieldSimulator()
    _reset(sim)
    sim.step(Action(np.array([10.0, 5.0])))
    _, _, th, v = sim.truth().robot
    assert v == pytest.approx(1.0 + 1.0 * 0.05)
    assert th == pytest.approx(math.pi / 6 * 0.05)
    for _ in range(20):
        sim.step(Action(np.array([-10.0, -5.0])))
    r = sim.truth().robot
    assert r[3] == 0.0  # v >= 0
    assert r[2] == pytest.approx(math.pi / 6 * 0.05 - 20 * math.pi / 6 * 0.05)
    sim = FieldSimulator(accel_max=0.5, turn_rate_max=0.1, max_speed=1.02)
    _reset(sim)
    sim.step(Action(np.array([10.0, 5.0])))
    assert sim.truth().robot[2] == pytest.approx(0.1 * 0.05)
    assert sim.truth().robot[3] == pytest.approx(1.02)
    with pytest.raises(ValueError, match="finite"):
        sim.step(Action(np.array([np.nan, 0.0])))


def test_same_seeds_same_episode():
    def episode(seed):
        sim = FieldSimulator()
        _reset(sim, {"sway_amplitude": 0.03}, seed=seed)
        out = []
        for k in range(200):
            sim.step(Action(np.array([0.2, 0.05 * math.sin(k)])))
            tr = sim.truth()
            out.append(np.concatenate([tr.human, tr.robot, sim.measure()]))
        return np.array(out)

    a, b, c = episode(1), episode(1), episode(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[:, :2], c[:, :2])  # other sway phase


def test_pickle_roundtrip():
    sim = FieldSimulator(dt=0.1)
    _reset(sim)
    sim.step(Action(np.zeros(2)))
    clone = pickle.loads(pickle.dumps(sim))
    _reset(clone)
    _reset(sim)
    for _ in range(5):
        sim.step(Action(np.ones(2)))
        clone.step(Action(np.ones(2)))
    np.testing.assert_array_equal(sim.truth().robot, clone.truth().robot)


@pytest.mark.parametrize(
    ("params", "key"),
    [
        ({"destinations": [[30, 20], [130, 5]]}, "destinations"),
        ({"destinations": [[30, 20, 1]]}, "destinations.0"),
        ({"destinations": []}, "destinations"),
        (
            {"obstacles": [{"kind": "circle", "center": [50, 50], "radius": -1}]},
            "obstacles.0.radius",
        ),
        ({"obstacles": [{"kind": "sector", "center": [50, 50], "radius": 3}]}, "obstacles.0"),
        ({"obstacles": [{"kind": "circle", "center": [50], "radius": 3}]}, "obstacles.0.center"),
        ({"obstacles": [{"kind": "box", "center": [50, 50], "radius": 3}]}, "obstacles.0.kind"),
        ({"obstacles": [{"kind": "circle", "center": [20, 11.6], "radius": 6}]}, "destinations"),
        ({"robot_start": [73.3, 13.3, 0, 1]}, "robot_start"),
        ({"robot_start": [1, 2, 3]}, "robot_start"),
        ({"robot_start": [1, 2, 3, -1]}, "robot_start"),
        ({"human_start": [30, 20]}, "destinations"),
        ({"arc_radius": 3.5, "rounding_margin": 2.0}, "arc_radius"),
        ({"dt": 0}, "dt"),
        ({"walls": True}, "walls"),
    ],
)
def test_invalid_layout_names_the_key(params, key):
    with pytest.raises(ParameterError) as info:
        FieldSimulator.validate_params(params)
    line = info.value.lines[0]
    assert line.startswith(f"simulator 'field'.{key}"), line


def test_the_layout_is_built_once_per_parameter_set(monkeypatch):
    calls = []
    real = FieldSimulator._checked_layout

    def counted(p):
        calls.append(p)
        return real(p)

    monkeypatch.setattr(FieldSimulator, "_checked_layout", staticmethod(counted))
    monkeypatch.setattr(field, "_LAYOUTS", {})
    params = {"destinations": [[30, 20], [50, 25]]}
    first, second = FieldSimulator(**params), FieldSimulator(**params)
    assert len(calls) == 1  # validation and construction, twice: one build
    assert first._pieces is second._pieces
    assert first._pieces == tuple(real(first.params))  # what a fresh build gives
    FieldSimulator(destinations=[[30, 20], [50, 30]])
    assert len(calls) == 2
    bad = {"obstacles": [{"kind": "circle", "center": [20, 11.6], "radius": 6}]}
    for _ in range(2):  # a failed check is not kept: it fails again
        with pytest.raises(ParameterError):
            FieldSimulator.validate_params(bad)
    assert len(calls) == 4


def test_path_detours_a_circle_on_a_leg():
    obstacles = [{"kind": "circle", "center": [20.0, 11.665], "radius": 1.0}]
    sim = FieldSimulator(obstacles=obstacles, destinations=[[30, 20], [50, 20]])
    _reset(sim, STILL)
    h = np.array([tr.human for tr in _run(sim)])
    r = np.linalg.norm(h - [20.0, 11.665], axis=1)
    assert r.min() == pytest.approx(5.0, abs=1e-6)


def test_traits_and_registration():
    spec = ParticipantsSpec.model_validate(
        {"count": 1, "traits": {k: dict(t.dist) for k, t in FieldSimulator.traits.items()}}
    )
    assert set(spec.traits) == set(FieldSimulator.traits)
    assert all(t.doc and t.source for t in FieldSimulator.traits.values())
    registry = Registry()
    field.hristudy_register_components(registry)
    assert registry.get("simulator", "field") is FieldSimulator
    with pytest.raises(ValueError, match="walking_speed"):
        _reset(FieldSimulator(), {"walking_speed": 0.0})


def test_robot_stops_at_a_semicircle():
    # drive east along y = 33 into the left half-disc centred (100, 33), r = 20
    sim = FieldSimulator(robot_start=[70.0, 33.0, 0.0, 1.5])
    _reset(sim, STILL)
    truths = _run(sim, lambda tr: [0.5, 0.0], max_steps=400)
    x = np.array([tr.robot[0] for tr in truths])
    assert x.max() == pytest.approx(80.0 - 0.3, abs=1e-4)
    assert truths[-1].extra["contact_obstacle"] == 1
    # a point just inside the true arc, off the polygon's vertices, is inside the shape
    scene = field._Scene(sim.params.obstacles)
    a = math.pi + 0.3
    inside = (100 + 19.999 * math.cos(a), 33 + 19.999 * math.sin(a))
    assert scene.space.point_query_nearest(inside, 0.0, scene.filter).distance < 0


class _Steer(Planner):
    """Conformance partner: accelerate gently and turn."""

    name: ClassVar[str] = "test-steer"

    def reset(self, *, rng, participant, world):
        pass

    def plan(self, t, robot, prediction, estimate):
        return Action(np.array([0.5, 0.2]))


@parametrize_with_checks([FieldSimulator], partners={"planner": _Steer})
def test_conformance(check):
    check()


def _weaving_episode(sim, monkeypatch, shortcuts: bool, seed: int):
    """Truths and readings of an episode in which the robot heads in turn for the circle
    and for the human (with random swerves), so contacts with both begin and end."""
    monkeypatch.setattr(field, "_SKIP_FAR_STEPS", shortcuts)
    _reset(sim, seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(1500):
        tr = sim.truth()
        out.append((tr, sim.measure()))
        if tr.done:
            break
        target = CIRCLE if (k // 80) % 2 == 0 else tr.human
        d = target - tr.robot[:2]
        heading = math.atan2(d[1], d[0]) + rng.normal(0, 0.3)
        err = (heading - tr.robot[2] + math.pi) % (2 * math.pi) - math.pi
        sim.step(Action(np.array([1.0 if tr.robot[3] < 2.0 else 0.0, 4.0 * err])))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_skipped_pymunk_steps_change_nothing(monkeypatch, seed):
    # the reference steps pymunk every time
    params = {
        "robot_start": [60.0, 9.0, 0.0, 1.0],
        "human_start": [62.0, 6.0],
        "turn_rate_min": -4.0,
        "turn_rate_max": 4.0,
    }
    fast = _weaving_episode(FieldSimulator(**params), monkeypatch, True, seed)
    ref = _weaving_episode(FieldSimulator(**params), monkeypatch, False, seed)
    assert len(fast) == len(ref)
    onsets = ref[-1][0].extra["contact_onsets"]
    kinds = [sum(tr.extra[f"contact_{c}"] for tr, _ in ref) for c in ("human", "obstacle")]
    assert onsets >= 2 and min(kinds) > 0  # the case is not trivial
    for (a, za), (b, zb) in zip(fast, ref, strict=True):
        assert a.t == b.t and a.collision == b.collision and a.done == b.done
        assert np.array_equal(a.human, b.human) and np.array_equal(a.robot, b.robot)
        assert np.array_equal(za, zb)
        assert a.extra.keys() == b.extra.keys()
        for k in a.extra:
            assert np.array_equal(a.extra[k], b.extra[k]), k


@pytest.mark.parametrize("handles", ["private", "public"])
def test_scene_queries_agree_with_pymunk(handles, monkeypatch):
    # independent check: pymunk's public point_query_nearest on points all over the field,
    # inside obstacles and close to their surfaces; "public": a pymunk without the private
    # cffi handles the fast path uses
    if handles == "public":
        import sys

        monkeypatch.setitem(sys.modules, "pymunk._chipmunk_cffi", None)  # import fails
    scene = field._Scene(FieldSimulator().params.obstacles)
    assert (scene._query is None) == (handles == "public")
    rng = np.random.default_rng(7)
    pts = np.vstack([rng.uniform(-5, 105, (3000, 2)), rng.normal([73.3, 13.3], 3.5, (500, 2))])
    pts = np.vstack([pts, rng.normal([100.0, 33.0], 20.0, (500, 2))])
    for x, y in pts.tolist():
        info = scene.space.point_query_nearest((x, y), math.inf, scene.filter)
        assert scene.distance(x, y) == info.distance
        for guess in (0.0, 0.5, 5.0):
            assert scene.distance(x, y, guess) == info.distance
        for within in (0.3, 1.0):
            hit = scene.space.point_query_nearest((x, y), within, scene.filter)
            assert scene.hit(x, y, within) == (hit.shape if hit is not None else None)
    assert field._Scene([]).distance(1.0, 2.0) == math.inf


def test_noise_drawn_in_blocks_is_the_stream_two_at_a_time():
    sim = FieldSimulator()
    _reset(sim, {"fix_noise_var": 2.0}, seed=3)
    rng = np.random.default_rng(103)  # the sensor stream _reset gives
    for _ in range(600):  # more than one block
        z = sim.measure()
        assert np.array_equal(z, sim.truth().human + math.sqrt(2.0) * rng.standard_normal(2))
