"""Synthetic results tables in the shape the framework writes (fixture ``make_table``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import pytest


def synth_table(
    *,
    n: int = 12,
    conditions: Sequence[str] = ("a", "b", "c"),
    trials: int = 3,
    effects: Mapping[str, float] | None = None,
    seed: int = 0,
    subject_sd: float = 1.0,
    noise_sd: float = 1.0,
    factors: Mapping[str, Mapping[str, str]] | None = None,
    trial_slope: Mapping[str, float] | None = None,
) -> pd.DataFrame:
    """One row per participant x condition x trial with metric ``score``.

    ``effects`` shifts a condition's mean, ``trial_slope`` adds a per-trial trend per condition,
    ``factors`` maps factor column -> condition -> level.
    """
    rng = np.random.default_rng(seed)
    effects = effects or {}
    trial_slope = trial_slope or {}
    rows = []
    for p in range(n):
        base = rng.normal(0, subject_sd)
        order = list(conditions)
        shift = p % len(order)
        order = order[shift:] + order[:shift]
        for pos, c in enumerate(order):
            for t in range(trials):
                row = {
                    "participant": p,
                    "condition": c,
                    "order": pos,
                    "trial": t,
                    "excluded": "",
                    "series_file": "",
                }
                for f, mapping in (factors or {}).items():
                    row[f] = mapping[c]
                row["score"] = (
                    10
                    + base
                    + effects.get(c, 0.0)
                    + trial_slope.get(c, 0.0) * t
                    + rng.normal(0, noise_sd)
                )
                rows.append(row)
    return pd.DataFrame(rows)


@pytest.fixture
def make_table():
    """The synthetic table builder :func:`synth_table`."""
    return synth_table
