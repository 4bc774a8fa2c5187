"""Task generalisation of paper 001 (Section 5.3) end to end, and the defaults left alone.

Reduced: one PIBBO rollout per goal per update (3 trials an update), no habituation; the
training study with one observer per case, the regression fitted from it, the test study with
two observers per group. Full size (HRISTUDY_SLOW=1): the shipped test study with the shipped
regression, checking the direction of the paper's claim (REFERENCE B 4).
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hristudy.core.cli import main

pytest.importorskip("dartpy")

STUDIES = Path(__file__).resolve().parents[2] / "studies"
FIRST = "[" + ", ".join(str(i) for i in range(15)) + "]"
FIRST_HAB = "[" + ", ".join(str(i) for i in range(30, 45)) + "]"
SECOND_HAB = "[" + ", ".join(str(i) for i in range(45, 60)) + "]"
LAST = "[" + ", ".join(str(i) for i in range(-15, 0)) + "]"
UPDATES = "[" + ", ".join(str(i) for i in range(30, 180)) + "]"


def _reduced(tmp_path: Path, name: str, changes: tuple[tuple[str, str], ...]) -> Path:
    """``studies/NAME.toml`` with each ``(old, new)`` replaced (each ``old`` must occur)."""
    text = (STUDIES / f"{name}.toml").read_text()
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new)
    out = tmp_path / f"{name}.toml"
    out.write_text(text)
    return out


def _reduced_train(tmp_path: Path) -> Path:
    return _reduced(
        tmp_path,
        "legible_transfer_train",
        (
            ("n_updates = 10", "n_updates = 1, rollouts_per_goal = 1"),
            ("trials = 150", "trials = 3"),
            ("count = 3\n", "count = 1\n"),
            (FIRST, "[0, 1, 2]"),
            (LAST, "[-3, -2, -1]"),
        ),
    )


def _reduced_test(tmp_path: Path) -> Path:
    return _reduced(
        tmp_path,
        "legible_transfer",
        (
            (
                "habituation_trials = 30, n_updates = 10",
                "habituation_trials = 0, n_updates = 2, rollouts_per_goal = 1",
            ),
            ("trials = 180", "trials = 6"),
            ("count = 6\n", "count = 2\n"),
            (UPDATES, "[0, 1, 2, 3, 4, 5]"),
            (FIRST_HAB, "[0, 1, 2]"),
            (SECOND_HAB, "[3, 4, 5]"),
            (LAST, "[-3, -2, -1]"),
        ),
    )


def test_shipped_transfer_studies_validate():
    assert main(["validate", str(STUDIES / "legible_transfer_train.toml")]) == 0
    assert main(["validate", str(STUDIES / "legible_transfer.toml")]) == 0


def test_transfer_reduced(tmp_path, legible_artifacts, run_study):
    from hristudy.core.results import RunFolder
    from hristudy.plugins.arm.lattice import CONFIGURATIONS, lattice_coordinates
    from hristudy.plugins.dmp.regression import WeightRegression, configuration_features

    train = run_study(_reduced_train(tmp_path), tmp_path / "train")
    assert len(train) == 6 * 3 and set(train.group) == set(train.condition)
    exports = RunFolder(tmp_path / "train").load_exports("planner")
    layouts = {(e["condition"], tuple(map(tuple, e["arrays"]["goal_plane"]))) for e in exports}
    for e in exports:
        config, side = e["condition"].split("-")
        assert np.array_equal(
            e["arrays"]["goal_plane"], lattice_coordinates(CONFIGURATIONS[config])
        )
        assert float(e["arrays"]["mounting_deg"]) == (0.0 if side == "same" else 180.0)
    assert len(layouts) == 6
    # the fit reads only the runs: twice the same bytes; 6 cases identify all 6 coefficients
    reg_a, reg_b = tmp_path / "a.npz", tmp_path / "legible_transfer_regression.npz"
    assert main(["legible-fit-regression", str(tmp_path / "train"), "--out", str(reg_a)]) == 0
    assert main(["legible-fit-regression", str(tmp_path / "train"), "--out", str(reg_b)]) == 0
    assert reg_a.read_bytes() == reg_b.read_bytes()
    model = WeightRegression.load(reg_b)
    assert model.rank == 6
    # the test study starts the trained group from the regression's weights for D
    test = run_study(_reduced_test(tmp_path), tmp_path / "test")
    assert set(test.group) == {"trained", "untrained"} and len(test) == 4 * 6
    covar = test[test.trial == 0].groupby("group")["planner.pibbo_covar_g0"].first()
    assert covar["trained"] == pytest.approx(100.0) and covar["untrained"] == pytest.approx(200.0)
    chi = configuration_features(lattice_coordinates(CONFIGURATIONS["D"]), 0.0)
    assert model.predict(chi).shape == (3, 3, 5)
    summary = (tmp_path / "test" / "summary.txt").read_text()
    assert "-20.0 %" in summary and "-10.0 %" in summary


def test_defaults_give_mains_numbers(tmp_path, legible_artifacts):
    """A short legible_adapt run (1 participant, 3 habituation trials, 1 update, 4 trials)
    gives the numbers it gave before the lattice and mounting options existed (recorded on
    main's code, commit 4c1dcac)."""
    text = (STUDIES / "legible_adapt.toml").read_text()
    text = text.replace(
        "habituation_trials = 30, n_updates = 10", "habituation_trials = 3, n_updates = 1"
    )
    text = text.replace("trials = 180", "trials = 18")
    study = tmp_path / "adapt.toml"
    study.write_text(text)
    args = ["run", str(study), "--out", str(tmp_path / "run"), "--no-progress", "--workers", "1"]
    # exits 1: the study's analyses name trials a 4-trial run does not have; the episodes stand
    main([*args, "--participants", "1", "--trials", "4"])
    table = pd.read_csv(tmp_path / "run" / "episodes.csv")
    v = [12.844723002395433, 11.91922910272849, 11.564708948673363, 8.746563209416905]
    assert table["planner.V"].tolist() == pytest.approx(v, rel=1e-9, abs=0)
    assert table["prediction_time"].tolist() == pytest.approx([1.19, 0.99, 1.03, 0.79], abs=1e-12)
    assert table["simulator.observed_goal"].tolist() == [0.0, 2.0, 0.0, 0.0]


def _updates(table: pd.DataFrame, column: str, trials) -> pd.Series:
    rows = table[table.trial.isin(trials)]
    return rows.groupby("group")[column].apply(lambda s: pd.to_numeric(s).mean())


def _full(run_study, tmp_path: Path) -> pd.DataFrame:
    return run_study(STUDIES / "legible_transfer.toml", tmp_path / "transfer")


@pytest.mark.slow
def test_transfer_claim(tmp_path, run_study):
    """What of claim 4 holds in our simulation (docs/replications/legible.md)."""
    table = _full(run_study, tmp_path)
    for column in ("planner.V", "planner.V_pred"):
        first = _updates(table, column, range(30, 45))
        last = _updates(table, column, range(165, 180))
        assert (last < first).all(), column
    second = _updates(table, "planner.V", range(45, 60))
    assert second["trained"] < _updates(table, "planner.V", range(30, 45))["trained"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not reproduced: the untrained V_pred falls more (-38 %)")
def test_transfer_claim_trained_falls_more(tmp_path, run_study):
    table = _full(run_study, tmp_path)
    first = _updates(table, "planner.V_pred", range(30, 45))
    last = _updates(table, "planner.V_pred", range(165, 180))
    change = (last - first) / first
    assert change["trained"] < change["untrained"]
