"""Console and files as a user meets them: plugins listing, check command, plots folder,
warnings, manifest provenance, dropping a [defaults] component."""

import json
import warnings

import pandas as pd

from hristudy.core.cli import main
from hristudy.core.registry import load_plugins


def _run(study, out, *extra):
    return main(["run", str(study), "--out", str(out), "--no-progress", "--workers", "1", *extra])


def test_plugins_takes_several_names_and_never_wraps_when_piped(capsys):
    assert main(["plugins", "toy-kf", "toy-walker"]) == 0
    out = capsys.readouterr().out
    assert "estimator toy-kf" in out and "simulator toy-walker" in out
    assert "planner toy-follow" not in out
    docs = [p["doc"] for p in json.loads(_json(capsys, "toy-kf"))["components"][0]["params"]]
    lines = out.splitlines()
    for doc in docs:  # each parameter's row is one line, whatever its length
        assert any(doc in line for line in lines), doc
    assert not any("│" in line for line in lines)  # a plain layout, no box drawing
    assert main(["plugins", "toy-kf", "toy-waker"]) == 2
    assert "did you mean 'toy-walker'" in capsys.readouterr().err


def _json(capsys, *names):
    capsys.readouterr()
    assert main(["plugins", "--json", *names]) == 0
    return capsys.readouterr().out


def test_check_command_runs_the_kit_without_pytest(capsys):
    assert main(["check", "toy-kf", "toy_gap"]) == 0
    out = capsys.readouterr().out
    assert "ok   ToyKalman-check_picklable" in out and "ok   Gap-check_metric_values" in out
    assert "FAIL" not in out
    assert main(["check", "toy-kff"]) == 2


def test_condition_drops_a_defaults_predictor_with_none(toy_text, write_study, capsys):
    text = toy_text + '\n[conditions.bare]\npredictor = "none"\n'
    # the condition has no predictor now, which its planner (toy-follow) needs
    assert main(["validate", str(write_study(text))]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert (
        "conditions.bare: planner 'toy-follow' needs 'prediction:mean' from the predictor, "
        "but the condition has no predictor" in err
    )
    assert "unknown predictor 'none'" not in err


def test_report_replaces_old_plots_and_keeps_the_listed_panel_order(
    toy_text, write_study, tmp_path
):
    text = toy_text + '\n[[plots]]\ntype = "trajectory"\nconditions = ["far+loose", "near+tight"]\n'
    study = write_study(text)
    run = tmp_path / "run"
    assert _run(study, run, "--participants", "1", "--plots") == 0
    stale = run / "plots" / "figure99_old.png"
    stale.write_bytes(b"")
    assert main(["report", str(run), "--plots"]) == 0
    assert not stale.exists()
    from hristudy.core.figures import _conditions

    rows = pd.DataFrame({"condition": pd.Categorical(["near+tight", "far+loose"])})
    assert _conditions(rows, ["far+loose", "near+tight"]) == ["far+loose", "near+tight"]
    ordered = pd.DataFrame(
        {"condition": pd.Categorical(["b", "a"], categories=["b", "a"], ordered=False)}
    )
    assert _conditions(ordered) == ["b", "a"]  # the study's order, not the alphabet's


def test_library_warnings_are_one_line_per_kind(toy_text, write_study, tmp_path, capsys):
    from hristudy.core import cli

    run = tmp_path / "run"
    assert _run(write_study(toy_text), run, "--participants", "1") == 0
    capsys.readouterr()
    with cli._collected_warnings() as caught:
        for _ in range(3):
            warnings.warn("covariance is singular", UserWarning, stacklevel=1)
        warnings.warn("x", RuntimeWarning, stacklevel=1)
    cli._warn_summary(caught)
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "warning: UserWarning: covariance is singular (3 times)",
        "warning: RuntimeWarning: x",
    ]


def test_manifest_says_what_the_commits_and_versions_are(toy_text, write_study, tmp_path):
    run = tmp_path / "run"
    assert _run(write_study(toy_text), run, "--participants", "1") == 0
    manifest = json.loads((run / "manifest.json").read_text())
    # the plugin packages, what they require and what the toy components import
    assert manifest["libraries"] == load_plugins().dependencies()
    assert {"scipy", "numpy", "pluggy", "hristudy-toy"} <= set(manifest["libraries"])
    assert "pytest" not in manifest["libraries"]  # a dev tool, not a library of the run
    # hristudy runs from its checkout here (an editable install): its own commit
    assert manifest["hristudy_commit"] and len(manifest["hristudy_commit"].split("+")[0]) == 40
    # the study file is in a temporary folder, in no repository
    assert manifest["study_repo"] is None and manifest["study_commit"] is None
    assert "git_commit" not in manifest


def test_manifest_names_the_study_files_repository_and_commit(toy_text, tmp_path):
    import subprocess

    repo = tmp_path / "lab"
    repo.mkdir()
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    study = repo / "toy.toml"
    study.write_text(toy_text)
    assert _run(study, tmp_path / "uncommitted", "--participants", "1") == 0
    manifest = json.loads((tmp_path / "uncommitted" / "manifest.json").read_text())
    assert manifest["study_repo"] == str(repo.resolve()) and manifest["study_commit"] is None
    subprocess.run([*git, "add", "toy.toml"], check=True)
    subprocess.run([*git, "commit", "-qm", "study"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert _run(study, tmp_path / "committed", "--participants", "1") == 0
    manifest = json.loads((tmp_path / "committed" / "manifest.json").read_text())
    assert manifest["study_repo"] == str(repo.resolve())
    assert manifest["study_commit"] == head.strip()
