"""The legibility observer ``arm-observer``: posterior by hand, commitment, learning, metric."""

import pickle

import numpy as np
import pytest

pytest.importorskip("dartpy")

from hristudy.core.types import Action, Participant, TrialOutcome
from hristudy.plugins.arm.kinematics import dls, fk, jacobian
from hristudy.plugins.arm.metrics import ArmObserver
from hristudy.plugins.arm.observer import ArmObserverSimulator

EXACT = {"perception_noise": 0.0, "rationality": 20.0, "confidence_threshold": 0.7}


def _episode(sim, goal, traits, seed=0, speed=0.2):
    """Drive the flange in a straight line to ``goal`` at ``speed``; return truths."""
    world = sim.reset(
        rng=np.random.default_rng(seed),
        sensor_rng=np.random.default_rng(seed + 1),
        participant=Participant(0, traits=traits),
    )
    info = world.info
    target = world.goals[goal]
    truths = [sim.truth()]
    for _ in range(800):
        q = truths[-1].robot[:7]
        x = truths[-1].robot[14:17]
        v = target - x
        n = np.linalg.norm(v)
        v = v / n * min(speed, 5 * n) if n > 1e-9 else v
        J = jacobian(info["dh"], q, info["base"], info["flange"], position_only=True)
        sim.step(Action(dls(J, v, 0.01)))
        truths.append(sim.truth())
        if truths[-1].done:
            break
    return world, truths


class _Record:
    """The parts of an EpisodeRecord the observer's learn() and metric read."""

    def __init__(self, world, truths, goal):
        self.t = np.array([tr.t for tr in truths])
        self.robot = np.array([tr.robot for tr in truths])
        self.extra = {k: np.array([tr.extra[k] for tr in truths]) for k in truths[0].extra}
        self.action_info = {"robot_goal": np.full(len(truths), float(goal))}
        self.world = world


def test_posterior_is_dragan_srinivasa_by_hand():
    sim = ArmObserverSimulator(robot_goal=-2)
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(0),
        participant=Participant(0, traits=EXACT),
    )
    obs = sim._human
    S = fk(world.info["dh"], world.info["start_q"], world.info["base"], world.info["flange"])[:3, 3]
    obs._start = S
    Q = S + 0.4 * (world.goals[2] - S)
    logp = 20.0 * np.array([np.linalg.norm(S - g) - np.linalg.norm(Q - g) for g in world.goals])
    expected = np.exp(logp) / np.exp(logp).sum()
    assert np.allclose(obs.infer(10, Q), expected, rtol=1e-12)
    assert obs.infer(10, Q).argmax() == 2


def test_commits_to_the_robot_goal_and_reaches_the_matching_human_goal():
    sim = ArmObserverSimulator(robot_goal=-2)
    world, truths = _episode(sim, 0, EXACT)
    guess = np.array([tr.extra["observer_guess"] for tr in truths])
    conf = np.array([tr.extra["observer_confidence"] for tr in truths])
    k = int(np.flatnonzero(guess >= 0)[0])
    assert guess[-1] == 0 and conf[k] >= 0.7 and conf[k - 1] < 0.7
    assert truths[-1].done
    # the hand ends on the observer's own goal 0 (x = 0.75 m, one hand radius up)
    assert np.allclose(truths[-1].human, [0.75, -0.1, 0.045], atol=1e-9)
    m = ArmObserver().compute(_Record(world, truths, 0))
    assert m["wrong_prediction"] == 0.0
    assert m["commit_time"] == pytest.approx(truths[k].t)
    assert m["prediction_time"] > m["commit_time"]  # plus the reaction time
    assert m["human_motion_time"] > 0


def test_learning_changes_state_only_in_learn_and_speeds_up_prediction():
    sim = ArmObserverSimulator(robot_goal=-2)
    _, truths = _episode(sim, 1, EXACT)
    before = pickle.dumps((sim.templates, sim.counts))
    first = next(tr.t for tr in truths if tr.extra["observer_guess"] >= 0)
    world, truths = _episode(sim, 1, EXACT)
    assert pickle.dumps((sim.templates, sim.counts)) == before  # reset/step learn nothing
    paths = [(world, truths)] + [_episode(sim, g, EXACT) for g in (0, 2)]
    for _ in range(5):
        for (w, tr), g in zip(paths, (1, 0, 2), strict=True):
            row = sim.learn(TrialOutcome(0, {}, _Record(w, tr, g)))
    assert row["observed_goal"] == 2.0 and row["seen_g1"] == 5.0 and row["seen_g0"] == 5.0
    assert set(row) == {"observed_goal", "seen_g0", "seen_g1", "seen_g2"}
    _, truths = _episode(sim, 1, EXACT)
    later = next(tr.t for tr in truths if tr.extra["observer_guess"] >= 0)
    assert later < first


def test_wrong_guesses_happen_with_a_low_threshold_and_noisy_perception():
    sim = ArmObserverSimulator(robot_goal=-2)
    traits = {"perception_noise": 0.05, "confidence_threshold": 0.5, "rationality": 20.0}
    wrong = 0
    for seed in range(12):
        world, truths = _episode(sim, 1, traits, seed=seed, speed=0.4)
        wrong += ArmObserver().compute(_Record(world, truths, 1))["wrong_prediction"]
    assert 0 < wrong < 12


@pytest.mark.parametrize("rest", [0.0, 0.5])
def test_commit_at_rest_guesses_when_the_robot_stalls_short_of_every_goal(rest):
    from hristudy.plugins.arm.observer import ArmObserverSimulator as Sim

    sim = Sim(robot_goal=-2, commit_at_rest=rest)
    traits = dict(EXACT, confidence_threshold=1.0)  # never confident enough by itself
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(1),
        participant=Participant(0, traits=traits),
    )
    info = world.info
    # 10 cm short of goal 1 on the line from the start: off every goal by more than 3 cm
    x0 = sim.truth().robot[14:17]
    stop = world.goals[1] + 0.10 * (x0 - world.goals[1]) / np.linalg.norm(x0 - world.goals[1])
    t_rest, committed = None, None
    for _ in range(600):
        tr = sim.truth()
        q, x = tr.robot[:7], tr.robot[14:17]
        v = stop - x
        n = np.linalg.norm(v)
        v = v / n * min(0.2, 5 * n) if n > 1e-9 else v
        J = jacobian(info["dh"], q, info["base"], info["flange"], position_only=True)
        sim.step(Action(dls(J, v, 0.01)))
        tr = sim.truth()
        if t_rest is None and np.linalg.norm(tr.extra["ee_velocity"]) < 0.02 and tr.t > 0.5:
            t_rest = tr.t
        if committed is None and tr.extra["observer_committed"]:
            committed = tr.t
    assert np.linalg.norm(world.goals - tr.robot[14:17], axis=1).min() > 0.05
    if rest == 0.0:
        assert committed is None
    else:
        assert t_rest is not None and committed == pytest.approx(t_rest + 0.5, abs=0.011)
        assert tr.extra["observer_guess"] == 1.0
