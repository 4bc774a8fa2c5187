"""Random streams derived from the one study seed with ``numpy.random.SeedSequence``.

Traits and the world depend on the participant (and trial) only, so every condition sees
the same participants and scenarios (common random numbers). Sensor noise, dropout and
component exploration are keyed by (participant, condition, trial, stream). Conditions are
keyed by a hash of their name, so adding a condition leaves the others' streams unchanged.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["name_key", "stream"]

TRAITS, WORLD, SENSOR, DROPOUT, ORDER = 1, 2, 3, 4, 5
COMPONENT = {"simulator": 10, "estimator": 11, "predictor": 12, "planner": 13}


def name_key(name: str) -> int:
    """A stable 32-bit integer for a name (independent of ``PYTHONHASHSEED``)."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "little")


def stream(seed: int, *key: int) -> np.random.Generator:
    """The generator of the stream ``key`` under the study ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=key))
