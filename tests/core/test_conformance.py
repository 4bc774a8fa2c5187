"""The conformance kit passes sound components and catches broken ones."""

import numpy as np
import pytest
from hristudy_toy.plugin import (
    EstimationError,
    Follow,
    LearningFollow,
    ToyExtrapolate,
    ToyKalman,
    Walker,
)

from hristudy.core.testing import ConformanceError, check_component, parametrize_with_checks
from hristudy.core.types import Estimate


@parametrize_with_checks([Walker, ToyKalman, ToyExtrapolate, Follow, LearningFollow])
def test_toy_components_conform(check):
    check()


class Mutating(ToyKalman):
    name = "mutating"

    def update(self, observation):
        if observation.z is not None:
            observation.z[0] += 1.0
        return super().update(observation)


class Random(ToyKalman):
    name = "random"

    def update(self, observation):
        est = super().update(observation)
        return Estimate(est.t, est.mean + np.random.default_rng().normal(), est.cov, est.labels)


class BadCov(ToyKalman):
    name = "bad-cov"

    def update(self, observation):
        est = super().update(observation)
        return Estimate(est.t, est.mean, -np.eye(4), est.labels)


class Unpicklable(ToyKalman):
    name = "unpicklable"

    def reset(self, *, rng, participant, world):
        super().reset(rng=rng, participant=participant, world=world)
        self.hook = lambda: None


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (Mutating, "mutated its input"),
        (Random, "same seeds after reset differ"),
        (BadCov, "not positive semi-definite"),
        (Unpicklable, "cannot be pickled"),
    ],
)
def test_broken_components_are_caught(cls, message):
    with pytest.raises(ConformanceError, match=message):
        check_component(cls)


def test_metric_class_is_not_a_component():
    with pytest.raises(ConformanceError, match="kind must be one of"):
        check_component(EstimationError)
