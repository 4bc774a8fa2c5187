"""The legible-motion studies (paper 001) end to end: reduced sizes, and the claims at full size.

Reduced: 2 participants, no habituation, 2 PIBBO updates (30 trials; ABBA 1 update, safety
2 trials); the first- and last-update blocks become trials 0-14 and the last 15. Full size
(HRISTUDY_SLOW=1): the study files as shipped, checking the direction of the paper's claims
(REFERENCE B 1, 2, 5).
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hristudy.core.cli import main

pytest.importorskip("dartpy")

STUDIES = Path(__file__).resolve().parents[2] / "studies"
FIRST = ", ".join(str(i) for i in range(30, 45))
REDUCED_FIRST = ", ".join(str(i) for i in range(15))


def _reduced(tmp_path: Path, name: str, updates: int = 2) -> Path:
    text = (STUDIES / f"{name}.toml").read_text()
    text = text.replace(
        "habituation_trials = 30, n_updates = 10", f"habituation_trials = 0, n_updates = {updates}"
    )
    text = text.replace("trials = 180", f"trials = {15 * updates}")
    text = text.replace(f"[{FIRST}]", f"[{REDUCED_FIRST}]").replace("trials = 15\n", "trials = 2\n")
    out = tmp_path / f"{name}.toml"
    out.write_text(text)
    return out


def test_adapt_reduced(tmp_path, legible_artifacts, run_study):
    study = _reduced(tmp_path, "legible_adapt")
    assert main(["validate", str(study)]) == 0
    table = run_study(study, tmp_path / "run", "--participants", "2")
    assert len(table) == 2 * 30
    upd = pd.to_numeric(table["planner.pibbo_update"])
    assert upd.iloc[:30].tolist() == [0.0] * 15 + [1.0] * 15
    for column in ("planner.V", "planner.V_pred", "prediction_time", "human_motion_time"):
        assert pd.to_numeric(table[column]).notna().all(), column
    assert set(pd.to_numeric(table["simulator.observed_goal"])) <= {0.0, 1.0, 2.0}
    summary = (tmp_path / "run" / "summary.txt").read_text()
    assert "paper vs ours" in summary and "-24.0 %" in summary
    from hristudy.core.results import RunFolder

    exports = RunFolder(tmp_path / "run").load_exports("planner")
    assert len(exports) == 2 and exports[0]["arrays"]["weights"].shape == (3, 3, 5)
    # task generalisation: the regression fitted on the exports starts a new planner there
    reg = tmp_path / "regression.npz"
    assert main(["legible-fit-regression", str(tmp_path / "run"), "--out", str(reg)]) == 0
    from hristudy.plugins.dmp.regression import WeightRegression, configuration_features

    model = WeightRegression.load(reg)
    a = exports[0]["arrays"]
    chi = configuration_features(a["goal_plane"], float(a["mounting_deg"]))
    # one layout: the fit is the per-goal mean of the two participants' converged weights
    mean = (exports[0]["arrays"]["weights"] + exports[1]["arrays"]["weights"]) / 2
    assert np.allclose(model.predict(chi), mean, atol=1e-9)


def test_abba_and_safety_reduced(tmp_path, legible_artifacts, run_study):
    abba = _reduced(tmp_path, "legible_abba", updates=1)
    table = run_study(abba, tmp_path / "abba", "--participants", "2")
    assert set(table.condition) == {"adaptive", "non-adaptive"}
    fixed = table[table.condition == "non-adaptive"]
    assert (pd.to_numeric(fixed["planner.pibbo_covar_g0"]) == 200.0).all()
    safety = _reduced(tmp_path, "legible_safety")
    table = run_study(safety, tmp_path / "safety", "--participants", "2")
    assert len(table) == 2 * 3 * 2
    assert pd.to_numeric(table["collision_onsets"]).notna().all()


def _full(run_study, tmp_path: Path, name: str) -> pd.DataFrame:
    return run_study(STUDIES / f"{name}.toml", tmp_path / name)


def _block_means(table: pd.DataFrame, column: str, trials) -> pd.Series:
    rows = table[table.trial.isin(trials)]
    return rows.groupby(["condition", "participant"])[column].apply(
        lambda s: pd.to_numeric(s).mean()
    )


@pytest.mark.slow
def test_adapt_claim_cost_falls(tmp_path, run_study):
    from scipy import stats

    table = _full(run_study, tmp_path, "legible_adapt")
    first = _block_means(table, "planner.V", range(30, 45))
    last = _block_means(table, "planner.V", range(165, 180))
    assert last.mean() < first.mean()
    assert stats.ttest_rel(first, last).pvalue < 0.05
    first = _block_means(table, "planner.V_pred", range(30, 45))
    last = _block_means(table, "planner.V_pred", range(165, 180))
    assert last.mean() < first.mean()


@pytest.mark.slow
def test_abba_claim_adaptive_falls_more(tmp_path, run_study):
    table = _full(run_study, tmp_path, "legible_abba")
    first = _block_means(table, "planner.V", range(30, 45)).groupby("condition").mean()
    last = _block_means(table, "planner.V", range(165, 180)).groupby("condition").mean()
    change = (last - first) / first
    assert change["adaptive"] < change["non-adaptive"] < 0


@pytest.mark.slow
def test_safety_claim_radial_field_has_no_contact(tmp_path, run_study):
    table = _full(run_study, tmp_path, "legible_safety")
    contacts = table.groupby("condition")["collision_onsets"].apply(
        lambda s: pd.to_numeric(s).sum()
    )
    assert contacts["field-radial"] == 0 < contacts["no-field"]
