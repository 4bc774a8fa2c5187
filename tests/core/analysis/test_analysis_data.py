"""Exclusions, unbalanced data and errors: handled the way each method allows, and said."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hristudy.core.analysis import (
    AnalysisError,
    default_descriptives,
    run_analyses,
    run_analysis,
)

pg = pytest.importorskip("pingouin")

# pingouin itself uses a pandas keyword that pandas 3.1 deprecates
pytestmark = pytest.mark.filterwarnings("ignore:The inplace keyword")


@pytest.fixture
def unbalanced(make_table):
    t = make_table(n=12, conditions=("a", "b", "c"), trials=2, effects={"c": 1.0}, seed=11)
    t.loc[t.participant == 2, "excluded"] = "failed attention check"
    t.loc[(t.participant == 4) & (t.condition == "b"), "excluded"] = "tracking lost"
    t = t[~((t.participant == 6) & (t.condition == "a"))]  # failed session: no rows
    t.loc[(t.participant == 8) & (t.condition == "c"), "score"] = np.nan  # metric not computed
    return t.reset_index(drop=True)


def test_excluded_rows_dropped_and_counted(unbalanced):
    r = run_analysis({"type": "descriptives", "metric": "score"}, unbalanced)
    assert "1 of 12 participants excluded (failed attention check: 1)." in r.notes
    assert any("1 further session of 1 participant excluded (tracking lost" in n for n in r.notes)
    n = r.tables["descriptives"].set_index("cell")["n"]
    assert n.to_dict() == {"a": 10, "b": 10, "c": 10}
    included = unbalanced[unbalanced.excluded == ""]
    means = included.groupby(["condition", "participant"]).score.mean().groupby("condition")
    assert r.tables["descriptives"].set_index("cell").loc["a", "M"] == pytest.approx(
        means.mean()["a"], abs=1e-9
    )


def test_rm_anova_complete_cases_like_pingouin(unbalanced):
    r = run_analysis({"type": "rm_anova", "metric": "score"}, unbalanced)
    assert any(
        "3 participant(s) dropped: incomplete cells (rm-ANOVA needs complete cases)" in n
        for n in r.notes
    )
    assert "n = 8 participants with complete cells." in r.notes
    included = unbalanced[unbalanced.excluded == ""].dropna(subset=["score"])
    cells = included.groupby(["participant", "condition"], as_index=False).score.mean()
    ref = pg.rm_anova(cells, dv="score", within="condition", subject="participant", effsize="np2")
    o = r.tables["anova"].iloc[0]
    assert pytest.approx(ref.F[0], abs=1e-6) == o.F and o.df2 == ref.ddof2[0] == 14


def test_posthoc_pairwise_deletion_uses_more_participants(unbalanced):
    listwise = run_analysis({"type": "posthoc", "metric": "score"}, unbalanced)
    pairwise = run_analysis(
        {"type": "posthoc", "metric": "score", "missing": "pairwise"}, unbalanced
    )
    assert set(listwise.tables["posthoc"]["n"]) == {8}
    assert set(pairwise.tables["posthoc"]["n"]) == {9}
    assert any("Pairwise deletion" in n for n in pairwise.notes) is False  # all pairs n = 9
    assert any("Holm correction over 3 comparison(s)" in n for n in pairwise.notes)


def test_paired_and_mixed_use_available_data(unbalanced):
    r = run_analysis({"type": "paired_t", "metric": "score", "levels": ["a", "b"]}, unbalanced)
    assert r.tables["paired_t"].iloc[0]["n"] == 9
    assert any("without both values left out: 4, 6" in n for n in r.notes)
    m = run_analysis({"type": "mixed_model", "formula": "score ~ condition"}, unbalanced)
    assert any("Unbalanced" in n and "all available observations" in n for n in m.notes)
    assert any(n.startswith("30 observations of 11 participants") for n in m.notes)


def test_where_and_trials_filters(make_table):
    conds = ["kf_greedy", "kf_mpc", "imm_greedy", "imm_mpc"]
    factors = {
        "estimator": {c: c.split("_")[0] for c in conds},
        "planner": {c: c.split("_")[1] for c in conds},
    }
    t = make_table(n=6, conditions=conds, trials=4, factors=factors, seed=0)
    r = run_analysis(
        {
            "type": "descriptives",
            "metric": "score",
            "within": "planner",
            "where": {"estimator": "imm"},
            "trials": [-1],
        },
        t,
    )
    expected = t[(t.estimator == "imm") & (t.trial == 3)].groupby("planner").score.mean()
    got = r.tables["descriptives"].set_index("cell")["M"]
    assert got.to_dict() == pytest.approx(expected.to_dict())
    pooled = run_analysis({"type": "descriptives", "metric": "score", "within": "planner"}, t)
    assert any("averaged over estimator" in n for n in pooled.notes)


def test_unknown_names_raise_clear_errors(make_table):
    t = make_table(n=4, conditions=("a", "b"))
    with pytest.raises(AnalysisError, match=r"unknown metric 'scre'; metric columns: score"):
        run_analysis({"type": "rm_anova", "metric": "scre"}, t, index=3)
    with pytest.raises(AnalysisError, match=r"analyses\[3\].*unknown factor 'planner'.*condition"):
        run_analysis({"type": "rm_anova", "metric": "score", "within": "planner"}, t, index=3)
    with pytest.raises(AnalysisError, match="no cell 'z'"):
        run_analysis({"type": "paired_t", "metric": "score", "levels": ["a", "z"]}, t)
    with pytest.raises(AnalysisError, match="columns: participant"):
        run_analysis({"type": "mixed_model", "formula": "score ~ planner"}, t)
    with pytest.raises(AnalysisError, match="no series loader"):
        run_analysis({"type": "fraction_in_band", "series": "d", "band": [0, 1]}, t)


def test_run_analyses_keeps_going(make_table):
    t = make_table(n=5, conditions=("a", "b", "c"))
    results = run_analyses(
        [
            {"type": "descriptives", "metric": "nope", "title": "Broken"},
            {"type": "rm_anova", "metric": "score"},
            {"type": "rm_anova", "metric": "score", "bogus": 1},
        ],
        t,
    )
    assert [r.error is None for r in results] == [False, True, False]
    assert results[0].title == "Broken" and "analyses[0] (Broken)" in results[0].error
    assert "invalid analysis" in results[2].error


def test_default_descriptives(make_table):
    t = make_table(n=5, conditions=("a", "b"))
    t["other"] = t["score"] * 2
    results = default_descriptives(t, ["score", "other", "missing"])
    assert [r.kind for r in results] == ["descriptives"] * 3
    assert results[0].tables["descriptives"]["cell"].tolist() == ["a", "b"]
    assert results[2].error and "missing" in results[2].error


def test_table_not_modified(make_table):
    t = make_table(n=5, conditions=("a", "b", "c"))
    before = t.copy()
    run_analyses(
        [
            {"type": "rm_anova", "metric": "score"},
            {"type": "mixed_model", "formula": "score ~ condition"},
        ],
        t,
    )
    pd.testing.assert_frame_equal(t, before)


def test_categorical_condition_order(make_table):
    t = make_table(n=5, conditions=("b", "a", "c"))
    t["condition"] = pd.Categorical(t["condition"], categories=["c", "b", "a"])
    r = run_analysis({"type": "descriptives", "metric": "score"}, t)
    assert r.tables["descriptives"]["cell"].tolist() == ["c", "b", "a"]
