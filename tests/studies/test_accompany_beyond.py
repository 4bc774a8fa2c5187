"""studies/accompany_2015.toml and studies/accompany_beyond.toml: they load, name the
components they should, and the 2015 preset's turn rate takes effect only in a world that
allows it. The beyond study itself runs at full size with HRISTUDY_SLOW=1."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hristudy.core.cli import main
from hristudy.core.study.resolve import resolve_study
from hristudy.core.types import Participant
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc import MPCPlanner

STUDIES = Path(__file__).resolve().parents[2] / "studies"


def _plan(name: str):
    path = STUDIES / name
    return resolve_study(path.read_text(), source=path)


def _world(sim):
    return sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(1),
        participant=Participant(0, {"walking_speed": 1.5}),
    )


def test_beyond_study_crosses_two_planners_with_four_models():
    plan = _plan("accompany_beyond.toml")
    names = {s.condition.name for s in plan.sessions}
    assert names == {f"{p}+{m}" for p in ("paper", "safe") for m in ("cv", "imm2", "imm3", "ukf")}
    assert len(plan.sessions) == 8 * 100


def test_2015_study_loads_and_its_preset_needs_the_wider_turn_rate():
    plan = _plan("accompany_2015.toml")
    assert len(plan.sessions) == 6 * 12
    world = _world(FieldSimulator())  # the field's default turn-rate bounds, +-pi/6
    with pytest.raises(ValueError, match="2015 objective's preset"):
        MPCPlanner(objective="2015").reset(
            rng=np.random.default_rng(0), participant=Participant(0), world=world
        )
    world = _world(FieldSimulator(turn_rate_min=-np.pi / 2, turn_rate_max=np.pi / 2))
    mpc = MPCPlanner(objective="2015")
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    assert mpc._sqp.s.turn_rate == (-np.pi / 2, np.pi / 2)


@pytest.mark.slow
def test_full_beyond_study_safe_system_has_no_contacts(tmp_path):
    out = tmp_path / "run"
    status = main(["run", str(STUDIES / "accompany_beyond.toml"), "--out", str(out),
                   "--no-progress", "--workers", "2"])  # fmt: skip
    assert status == 0
    table = pd.read_csv(out / "episodes.csv", keep_default_na=False)
    safe = table[table.condition == "safe+ukf"]
    assert len(safe) == 100 and (safe.human_contact_count == 0).all()
    assert (table.obstacle_contact_count == 0).all()
    # the "most of the time": the distance error in [0, 1] m over half the walk
    assert safe.dist_err_pct_band.mean() > 50.0


def test_safety_study_compares_the_paper_system_with_ours_over_100_walkers():
    plan = _plan("accompany_safety.toml")
    assert {s.condition.name for s in plan.sessions} == {"paper", "safe"}
    assert len(plan.sessions) == 2 * 100
    safe = next(s for s in plan.sessions if s.condition.name == "safe")
    assert safe.condition.components["planner"].params["preset"] == "safe"
    assert safe.condition.components["estimator"].name == "imm-ukf"
