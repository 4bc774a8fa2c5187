"""End-to-end runs of the toy study through the CLI: failures, resume, executors, report."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from hristudy.core.cli import main


def _run(study, out, *extra):
    return main(["run", str(study), "--out", str(out), "--no-progress", *extra])


def test_run_writes_the_run_folder(toy_text, write_study, tmp_path, capsys):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    run = tmp_path / "run"
    for name in ("study.toml", "resolved.json", "manifest.json", "episodes.csv", "summary.txt"):
        assert (run / name).is_file(), name
    table = pd.read_csv(run / "episodes.csv", keep_default_na=False)
    assert len(table) == 4 * 4 * 2  # participants x conditions x trials
    assert list(table.columns[:10]) == [
        "participant",
        "group",
        "condition",
        "order",
        "trial",
        "excluded",
        "excluded_from",
        "series_file",
        "gap",
        "estimator",
    ]
    assert {"toy_gap", "toy_est_error", "toy_steps"} <= set(table.columns)
    # factor levels match the condition names
    assert (table["gap"] + "+" + table["estimator"] == table["condition"]).all()
    # every participant sees every condition once, in a counterbalanced order
    orders = table[table.trial == 0].sort_values("order").groupby("participant")["condition"]
    assert len({tuple(o) for _, o in orders}) == 4
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["seed"] == 7 and "hristudy-toy" in manifest["distributions"]
    assert manifest["plugins"][-1] == "toy"
    resolved = json.loads((run / "resolved.json").read_text())
    near_tight = next(c for c in resolved["conditions"] if c["name"] == "near+tight")
    assert near_tight["components"]["planner"]["params"]["gap"] == 0.5
    assert near_tight["components"]["estimator"]["params"] == {"q": 0.5, "r": 0.1}
    summary = (run / "summary.txt").read_text()
    assert "toy_gap" in summary and "toy plugin: 32 episodes" in summary
    series = dict(__import__("numpy").load(run / table.series_file[0]))
    assert {"t", "human", "robot", "est_mean", "action", "gap", "info.distance"} <= set(series)


def test_common_random_numbers_across_conditions(toy_text, write_study, tmp_path):
    """Traits and the world depend on the participant only: the episode lengths match."""
    study = write_study(toy_text)
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    table = pd.read_csv(tmp_path / "run" / "episodes.csv")
    steps = table.pivot_table(
        index=["participant", "trial"], columns="condition", values="toy_steps"
    )
    assert (steps.nunique(axis=1) == 1).all()
    assert steps.iloc[:, 0].nunique() > 1  # but participants differ


def test_failing_plugin_fails_its_session_only(toy_text, write_study, tmp_path):
    text = toy_text.replace(
        'planner = "toy-follow"', 'planner = { name = "toy-follow", fail_participant = 2 }'
    )
    study = write_study(text)
    assert _run(study, tmp_path / "run", "--workers", "2") == 1
    table = pd.read_csv(tmp_path / "run" / "episodes.csv")
    assert set(table.participant) == {0, 1, 3}
    assert len(table) == 3 * 4 * 2
    summary = (tmp_path / "run" / "summary.txt").read_text()
    assert "Failed sessions" in summary and "planner exploded" in summary
    stored = [
        json.loads(p.read_text()) for p in (tmp_path / "run" / "sessions").glob("*/session.json")
    ]
    failed = [f for f in stored if f["error"] is not None]
    assert {f["participant"] for f in failed} == {2} and len(failed) == 4
    for f in failed:
        assert (
            f["error"] == "trial 0: planner 'toy-follow': RuntimeError: planner exploded on purpose"
        )
        assert "Traceback" in f["traceback"]


def _csv(run):
    return (run / "episodes.csv").read_bytes()


def test_interrupted_run_resumes_to_the_same_table(toy_text, write_study, tmp_path):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "whole", "--workers", "1") == 0
    command = [
        sys.executable,
        "-m",
        "hristudy.core.cli",
        "run",
        str(study),
        "--out",
        str(tmp_path / "cut"),
        "--workers",
        "1",
        "--no-progress",
    ]
    killed = subprocess.run(
        command, env={**os.environ, "HRISTUDY_TOY_KILL_AT": "2"}, capture_output=True, check=False
    )
    assert killed.returncode == -9
    cut = tmp_path / "cut"
    assert not (cut / "episodes.csv").exists()
    stamps = {
        p.name: (p / "session.json").stat().st_mtime_ns
        for p in (cut / "sessions").iterdir()
        if not p.name.startswith(".")
    }
    assert 0 < len(stamps) < 16
    assert _run(study, cut) == 2  # an existing folder needs --resume
    assert _run(study, cut, "--resume", "--workers", "2") == 0
    assert f"{16 - len(stamps)} run" in (cut / "summary.txt").read_text()
    assert _csv(cut) == _csv(tmp_path / "whole")
    assert _series(cut) == _series(tmp_path / "whole")
    for name, stamp in stamps.items():  # finished sessions were kept, not redone
        assert (cut / "sessions" / name / "session.json").stat().st_mtime_ns == stamp


def test_identical_results_sequential_pooled_and_dask(toy_text, write_study, tmp_path):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "w1", "--workers", "1") == 0
    assert _run(study, tmp_path / "w2", "--workers", "2") == 0
    assert _run(study, tmp_path / "dask", "--executor", "dask", "--workers", "2") == 0
    assert _csv(tmp_path / "w1") == _csv(tmp_path / "w2") == _csv(tmp_path / "dask")
    # the stored series too, byte for byte (whichever process ran the session)
    assert _series(tmp_path / "w1") == _series(tmp_path / "w2") == _series(tmp_path / "dask")


def _series(run):
    files = sorted((run / "sessions").glob("*/*.npz"))
    assert files
    return {str(f.relative_to(run)): f.read_bytes() for f in files}


def test_reduced_size_overrides(toy_text, write_study, tmp_path):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "run", "--participants", "2", "--trials", "1") == 0
    table = pd.read_csv(tmp_path / "run" / "episodes.csv")
    assert len(table) == 2 * 4 * 1
    assert main(["report", str(tmp_path / "run"), "--format", "csv"]) == 0


def test_report_reanalyses_without_simulating(toy_text, write_study, tmp_path, capsys):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    capsys.readouterr()
    sessions = sorted((tmp_path / "run" / "sessions").iterdir())
    stamps = [p.stat().st_mtime_ns for p in sessions]
    changed = write_study(
        toy_text + '\n[[analyses]]\ntype = "rm_anova"\nmetric = "toy_gap"\nwithin = "gap"\n',
        "changed.toml",
    )
    assert main(["report", str(tmp_path / "run"), "--study", str(changed), "--format", "json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert records and any("F" in json.dumps(r) for r in records)
    assert [
        p.stat().st_mtime_ns for p in sorted((tmp_path / "run" / "sessions").iterdir())
    ] == stamps
    assert main(["report", str(tmp_path / "run"), "--format", "markdown"]) == 0
    assert "toy_gap" in capsys.readouterr().out


def test_report_refuses_a_different_study(toy_text, write_study, tmp_path, capsys):
    study = write_study(toy_text)
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    other = write_study(toy_text.replace("seed = 7", "seed = 8"), "other.toml")
    assert main(["report", str(tmp_path / "run"), "--study", str(other)]) == 2
    assert "none of the study's sessions" in capsys.readouterr().err


def test_exclusions_mark_rows(toy_text, write_study, tmp_path):
    text = toy_text + '\n[[participants.exclude]]\nids = [1]\nreason = "sensor failure"\n'
    study = write_study(text)
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    table = pd.read_csv(tmp_path / "run" / "episodes.csv", keep_default_na=False)
    assert set(table.loc[table.excluded != "", "participant"]) == {1}
    assert (
        "participant 1 excluded: sensor failure" in (tmp_path / "run" / "summary.txt").read_text()
    )


@pytest.mark.parametrize("flag", [["--json"], []])
def test_plugins_command(flag, capsys):
    assert main(["plugins", *flag]) == 0
    out = capsys.readouterr().out
    if flag:
        data = json.loads(out)
        walker = next(c for c in data["components"] if c["name"] == "toy-walker")
        assert walker["plugin"] == "toy" and walker["kind"] == "simulator"
        names = {p["name"] for p in walker["params"]}
        assert names == {"step", "length", "sway", "contact", "practice_gain"}
    else:
        assert "toy-walker" in out and "walk length" in out


def test_third_party_cli_command(capsys):
    assert main(["toy-hello"]) == 0
    assert "hello from toy" in capsys.readouterr().out


def test_usage_errors_exit_2(toy_text, write_study, tmp_path, capsys):
    study = write_study(toy_text)
    assert main(["run", str(study), "--resume"]) == 2
    assert main(["run", str(study), "--workers", "0", "--out", str(tmp_path / "x")]) == 2
    assert main(["run", str(study), "--scheduler", "tcp://x:1"]) == 2
    assert main(["bogus"]) == 2
    assert main(["report", str(tmp_path)]) == 2


def test_exclusion_on_an_unknown_metric(toy_text, write_study, tmp_path, capsys):
    # every metric of the toy study declares its columns, so this is found before the run
    text = toy_text + '\n[[participants.exclude]]\nmetric = "toy_gapp"\nabove = 1\nreason = "x"\n'
    assert _run(write_study(text), tmp_path / "run", "--workers", "1") == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "participants.exclude.0.metric: unknown metric 'toy_gapp'" in err
    assert "did you mean 'toy_gap'" in err
    assert not (tmp_path / "run").exists()  # nothing written


def test_unknown_component_in_plugins_command(capsys):
    assert main(["plugins", "toy-waker"]) == 2
    assert "did you mean 'toy-walker'" in capsys.readouterr().err


def test_study_may_name_a_plugin_also_loaded_by_entry_point(toy_text, write_study, capsys):
    text = toy_text.replace("[study]\n", '[study]\nplugins = ["hristudy_toy.plugin"]\n')
    assert main(["validate", str(write_study(text))]) == 0
    text = toy_text.replace("[study]\n", '[study]\nplugins = ["no_such_plugin_mod"]\n')
    assert main(["validate", str(write_study(text, "bad.toml"))]) == 2
    assert "bad.toml:" in capsys.readouterr().err


def test_results_are_readable_by_others(toy_text, write_study, tmp_path):
    assert _run(write_study(toy_text), tmp_path / "run", "--workers", "1") == 0
    assert (tmp_path / "run" / "episodes.csv").stat().st_mode & 0o044 == 0o044


def test_dask_scheduler_address(toy_text, write_study, tmp_path):
    from distributed import LocalCluster

    study = write_study(toy_text)
    assert _run(study, tmp_path / "w1", "--workers", "1", "--participants", "2") == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert (
            _run(
                study,
                tmp_path / "remote",
                "--executor",
                "dask",
                "--scheduler",
                address,
                "--participants",
                "2",
            )
            == 0
        )
    assert _csv(tmp_path / "w1") == _csv(tmp_path / "remote")


def test_progress_bar_with_a_worker_pool(toy_text, write_study, tmp_path, capsys):
    study = write_study(toy_text)
    status = main(
        ["run", str(study), "--out", str(tmp_path / "run"), "--workers", "2", "--participants", "2"]
    )
    assert status == 0
    assert "8/8" in capsys.readouterr().err  # the bar, on stderr, reached the end
