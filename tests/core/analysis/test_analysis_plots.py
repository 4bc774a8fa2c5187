"""Plots: PNG files from a small table."""

from __future__ import annotations

import numpy as np
import pytest

from hristudy.core.analysis import plots, run_analyses

pytest.importorskip("matplotlib")

PNG = b"\x89PNG\r\n\x1a\n"


def test_plots_written(make_table, tmp_path):
    t = make_table(n=6, conditions=("a", "b"), trials=4, seed=0)
    t["series_file"] = [f"ep{i}.npz" for i in range(len(t))]
    rng = np.random.default_rng(0)

    def load(name):
        n = 50 + int(name[2:-4]) % 3  # lengths differ slightly between episodes
        return {"t": np.arange(n) * 0.05, "gap": 1 + 0.3 * rng.standard_normal(n)}

    specs = [
        {"type": "rm_anova", "metric": "score"},
        {"type": "descriptives", "metric": "score"},  # same plots as above: drawn once
        {"type": "paired_t", "metric": "score", "blocks": [[0], [-1]]},
        {"type": "fraction_in_band", "series": "gap", "band": [0.7, 1.3]},
    ]
    results = run_analyses(specs, t, load)
    paths = plots(results, t, tmp_path / "plots", load)
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "00_repeated_measures_anova_score_by_condition_box.png",
            "00_repeated_measures_anova_score_by_condition_trials.png",
            "02_paired_t_test_score_trials_1_vs_0_trials.png",
            "03_fraction_of_time_in_band_gap_in_0_7_1_3_series.png",
        ]
    )
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(PNG) and len(data) > 1000


def test_plots_from_specs_skip_what_cannot_be_drawn(make_table, tmp_path):
    t = make_table(n=4, conditions=("a", "b"), trials=1)
    with pytest.warns(UserWarning, match="skipped"):
        paths = plots(
            [
                {"type": "descriptives", "metric": "score"},
                {"type": "fraction_in_band", "series": "gap", "band": [0, 1]},
            ],
            t,
            tmp_path,
        )
    assert [p.name for p in paths] == ["00_descriptives_score_by_condition_box.png"]
