"""Goal lattice and mounting of paper 001 Section 5.3 (``hristudy.plugins.arm.lattice``).

Independent checks: Figure 7's features as the paper's text gives them (Section 5.3), cell
positions and lines of sight by hand, reachability by resolved-rate IK on the DH model (not
the simulator's dartpy scene), and the observer's posterior recomputed by hand in its view.
"""

import math

import numpy as np
import pytest

from hristudy.core.params import ParameterError
from hristudy.core.types import Participant
from hristudy.plugins.arm.kinematics import fk, jacobian
from hristudy.plugins.arm.lattice import (
    CONFIGURATIONS,
    DEFAULT_CENTRE,
    DEFAULT_SPACING,
    cell_positions,
    eye_position,
    lattice_coordinates,
    project_to_plane,
)
from hristudy.plugins.arm.models import LWR4
from hristudy.plugins.dmp.ik import truncated_pinv
from hristudy.plugins.dmp.regression import configuration_features

ALL_CELLS = [[c, r] for r in range(3) for c in range(3)]


def _features(config, mounting=0.0):
    return configuration_features(lattice_coordinates(CONFIGURATIONS[config]), mounting)


def test_figure_7_features_match_the_papers_examples():
    # Section 5.3: G1 in 7A: distances 0.5 and 1, angles 0 and 0
    g1 = _features("A")[0]
    assert np.allclose(g1, [0.5, 1.0, 0.0, 0.0, 0.0])
    # G2 in 7B: angles 90 and -90; G2 in 7C: 45 and -135 (distances 0.5 and 0.5 sqrt 2)
    assert np.allclose(_features("B")[1][2:4], [90.0, -90.0])
    assert np.allclose(_features("C", 180.0)[1], [math.sqrt(0.5)] * 2 + [45.0, -135.0, 180.0])
    # D (assumed triangle): G1 on top sees G2 and G3 below at +-26.6 deg from the vertical
    assert np.allclose(
        _features("D")[0][:4], [math.sqrt(1.25)] * 2 + [-116.565, -63.435], atol=1e-3
    )
    assert len({CONFIGURATIONS[c] for c in "ABCD"}) == 4


def test_cells_by_hand():
    c, s = np.array([1.0, 0.1, 0.3]), 0.2
    assert np.allclose(lattice_coordinates([[0, 0], [2, 1]]), [[0, 0], [1, 0.5]])
    p = cell_positions([[0, 0], [1, 1], [2, 2], [2, 0]], c, s)
    assert np.allclose(p, [[1.0, -0.1, 0.1], [1.0, 0.1, 0.3], [1.0, 0.3, 0.5], [1.0, 0.3, 0.1]])
    with pytest.raises(ValueError, match=r"0\.\.2"):
        lattice_coordinates([[3, 0]])


def test_lines_of_sight_by_hand():
    eye = np.array([0.25, 0.0, 0.7])
    # lambda = (1.0 - 0.25) / (1.5 - 0.25) = 0.6
    assert np.allclose(project_to_plane([1.5, 0.1, 0.2], eye, 1.0), [1.0, 0.06, 0.4])
    on_plane = np.array([[1.0, 0.3, 0.1], [1.0, -0.2, 0.45]])
    assert np.allclose(project_to_plane(on_plane, eye, 1.0), on_plane)
    with pytest.raises(ValueError, match="depth"):
        project_to_plane([0.25, 1.0, 1.0], eye, 1.0)
    # the same-side eye is the opposite one turned by 180 deg about the lattice's vertical axis
    assert np.allclose(eye_position(180.0, DEFAULT_CENTRE), [0.25, 0.0, 0.7])
    assert np.allclose(eye_position(0.0, DEFAULT_CENTRE), [1.75, 0.0, 0.7])


def _straight_reach(goal, steps=300):
    """Resolved-rate IK (the DMP planners' truncated J+) along the line from the start pose,
    joints clipped at the limits; returns the final error (m) and the least joint margin."""
    m = LWR4
    q = m.start_q.copy()
    x0 = fk(m.dh, q, m.base, m.flange)[:3, 3]
    margin = np.inf
    for k in range(1, steps + 1):
        target = x0 + (goal - x0) * k / steps
        for _ in range(3):
            x = fk(m.dh, q, m.base, m.flange)[:3, 3]
            J = jacobian(m.dh, q, m.base, m.flange, position_only=True)
            q = np.clip(q + truncated_pinv(J) @ (target - x), m.joint_lower, m.joint_upper)
        margin = min(margin, float(np.min(m.joint_upper - np.abs(q))))
    return float(np.linalg.norm(fk(m.dh, q, m.base, m.flange)[:3, 3] - goal)), margin


@pytest.mark.parametrize("mounting", [0.0, 180.0])
def test_every_cell_is_reachable_in_both_mountings(mounting):
    pytest.importorskip("dartpy")
    from hristudy.plugins.arm.simulator import ArmSimulator

    sim = ArmSimulator(goal_cells=ALL_CELLS, mounting_deg=mounting)
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(0),
        participant=Participant(0),
    )
    assert world.info["mounting_deg"] == mounting
    assert world.info["goal_plane"] == [[c / 2, r / 2] for c, r in ALL_CELLS]
    assert np.allclose(world.goals, cell_positions(ALL_CELLS, DEFAULT_CENTRE, DEFAULT_SPACING))
    # the robot itself is where the authors mount it in both mountings
    assert np.allclose(world.info["base"], LWR4.base) and world.info["start_q"] == list(
        LWR4.start_q
    )
    for goal in world.goals:
        err, margin = _straight_reach(goal)
        assert err < 1e-4 and margin > math.radians(10.0), (goal, err, math.degrees(margin))


def test_goal_config_sets_goals_and_goal_plane():
    pytest.importorskip("dartpy")
    from hristudy.plugins.arm.simulator import ArmSimulator

    sim = ArmSimulator(goal_config="C", mounting_deg=180.0, robot_goal=-2)
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(0),
        participant=Participant(0),
    )
    assert world.info["goal_plane"] == [[1.0, 1.0], [0.5, 0.5], [0.0, 0.0]]
    assert np.allclose(world.goals[1], DEFAULT_CENTRE)
    assert np.allclose(world.goals[0] - world.goals[2], [0, 0.3, 0.3])
    for bad, match in (
        ({"goal_config": "A", "goal_cells": [[0, 0]]}, "not both"),
        ({"goal_config": "A", "goals": [[1.0, 0.0, 0.3]]}, "lattice"),
        ({"goal_cells": [[0, 3]]}, "0..2"),
        ({"mounting_deg": 90.0}, "0 or 180"),
        ({"goal_cells": [[0, 0], [1, 1]], "robot_goal": 2}, "goal index"),
    ):
        with pytest.raises(ParameterError, match=match):
            ArmSimulator.validate_params(bad)


def test_an_observer_eye_on_the_goal_plane_is_rejected_at_its_key():
    from hristudy.plugins.arm.observer import ArmObserverSimulator

    where = "world 'arm-observer'"
    with pytest.raises(ParameterError, match=r"observer_eye: must be at least 0.05 m off"):
        ArmObserverSimulator.validate_params({"observer_eye": [1.02, 0.0, 0.7]}, where)
    with pytest.raises(ParameterError, match="observer_eye"):
        ArmObserverSimulator.validate_params({"observer_eye": [1.0, 0.0]}, where)
    p = ArmObserverSimulator.validate_params({"observer_eye": [0.25, 0.0, 0.7]}, where)
    assert p.observer_eye == [0.25, 0.0, 0.7]


def test_defaults_keep_the_legacy_world():
    pytest.importorskip("dartpy")
    from hristudy.plugins.arm.observer import ArmObserverSimulator

    sim = ArmObserverSimulator()
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(0),
        participant=Participant(0),
    )
    assert np.array_equal(world.goals, LWR4.goals)
    assert world.info["goal_plane"] == [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]
    assert world.info["mounting_deg"] == 180.0  # the human faces the robot
    assert sim.view is None and sim._human.view is None
    assert np.array_equal(sim.human_goals[:, 2], [0.0, 0.0, 0.0])


EXACT = {"perception_noise": 0.0, "rationality": 20.0, "confidence_threshold": 1.0}


def _posteriors(mounting):
    """Posterior of the observer over a fixed flange path (straight toward G2 of config B)."""
    from hristudy.core.types import Action
    from hristudy.plugins.arm.kinematics import dls
    from hristudy.plugins.arm.observer import ArmObserverSimulator

    sim = ArmObserverSimulator(goal_config="B", mounting_deg=mounting, robot_goal=-2)
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(0),
        participant=Participant(0, traits=EXACT),
    )
    info = world.info
    out, ees = [], []
    for _ in range(60):
        tr = sim.truth()
        q, x = tr.robot[:7], tr.robot[14:17]
        v = world.goals[2] - x
        v = 0.2 * v / np.linalg.norm(v)
        J = jacobian(info["dh"], q, info["base"], info["flange"], position_only=True)
        sim.step(Action(dls(J, v, 0.01)))
        out.append(sim.truth().extra["observer_posterior"])
        ees.append(sim.truth().robot[14:17])
    return sim, world, np.array(out), np.array(ees)


def test_the_mounting_changes_what_the_observer_sees():
    pytest.importorskip("dartpy")
    sim0, world, post0, ee0 = _posteriors(0.0)
    sim180, _, post180, ee180 = _posteriors(180.0)
    assert np.allclose(ee0, ee180)  # the same flange path ...
    assert np.abs(post0 - post180).max() > 0.05  # ... looks different from the two sides
    # by hand: Dragan & Srinivasa's posterior on the lines of sight from the mounting's eye
    for sim, post in ((sim0, post0), (sim180, post180)):
        eye = sim.view.eye
        goals = project_to_plane(world.goals, eye, 1.0)
        start = project_to_plane(_start_flange(), eye, 1.0)
        q = project_to_plane(ee0[-1], eye, 1.0)
        logp = 20.0 * (np.linalg.norm(start - goals, axis=1) - np.linalg.norm(q - goals, axis=1))
        assert np.allclose(post[-1], np.exp(logp) / np.exp(logp).sum(), rtol=1e-9)


def _start_flange():
    return fk(LWR4.dh, LWR4.start_q, LWR4.base, LWR4.flange)[:3, 3]


def test_the_lattice_observer_world_conforms():
    pytest.importorskip("dartpy")
    from hristudy.core.registry import load_plugins
    from hristudy.core.testing import check_component
    from hristudy.plugins.arm.observer import ArmObserverSimulator

    params = {"goal_config": "D", "mounting_deg": 0.0, "commit_at_rest": 0.5, "robot_goal": 1}
    check_component((ArmObserverSimulator, params), registry=load_plugins(autoload=False).registry)
