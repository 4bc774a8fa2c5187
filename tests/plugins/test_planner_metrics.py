"""planner_info: Action.info keys counted per episode."""

import numpy as np
import pytest
from hristudy_toy.plugin import Follow, ToyExtrapolate, ToyKalman, Walker

from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Action, Participant
from hristudy.plugins.planner_metrics import PlannerInfo


class Flaky(Follow):
    """Reports a fallback at every third control step."""

    name = "flaky"

    def plan(self, t, robot, prediction, estimate):
        action = super().plan(t, robot, prediction, estimate)
        self.calls = getattr(self, "calls", 0) + 1
        return Action(action.u, {"fallback": float(self.calls % 3 == 0), "horizon": 5.0})


def _record():
    streams = EpisodeStreams(*(np.random.default_rng([0, i]) for i in range(6)))
    return run_episode(
        Walker(length=100),
        ToyKalman(),
        ToyExtrapolate(),
        Flaky(),
        Schedule(control_rate=2, max_time=6.0),
        Participant(0, {"speed": 1.0}),
        streams,
    )


def test_counts_fractions_and_means():
    rec = _record()
    out = PlannerInfo().compute(rec)
    assert len(rec.ctrl_t) == 12  # 6 s at 2 Hz, the planner called at each
    assert out["planner_fallback_count"] == 4  # calls 3, 6, 9, 12
    assert out["planner_fallback_fraction"] == pytest.approx(4 / 12)
    assert out["planner_fallback_mean"] == pytest.approx(4 / 12)
    assert out["planner_horizon_mean"] == 5.0
    assert set(out) == {
        f"planner_{k}_{s}" for k in ("fallback", "horizon") for s in ("count", "fraction", "mean")
    }


def test_requested_key_never_reported_is_nan():
    out = PlannerInfo(keys=["infeasible"]).compute(_record())
    assert out["planner_infeasible_count"] == 0
    assert np.isnan(out["planner_infeasible_fraction"])
