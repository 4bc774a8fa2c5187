"""Bad study files: exit status 2, the key path and the line, nothing written."""

import re

import pytest

from hristudy.core.cli import main


def _broken(toy_text: str, old: str, new: str) -> str:
    assert old in toy_text
    return toy_text.replace(old, new, 1)


CASES = {
    "unknown key": (
        "[schedule]\nsensor_rate = 10.0",
        "[schedule]\nsensor_rat = 10.0",
        r"toy\.toml:\d+: schedule\.sensor_rat: unknown key; did you mean 'sensor_rate'\?",
    ),
    "wrong type": (
        "count = 4",
        'count = "four"',
        r"toy\.toml:\d+: participants\.count: .*integer.*got 'four'",
    ),
    "out of range": (
        "near = { planner = { gap = 0.5 } }",
        "near = { planner = { gap = -0.5 } }",
        r"toy\.toml:\d+: factors\.gap\.near\.planner\.gap: must be >= 0, got -0\.5",
    ),
    "unknown plugin": (
        'planner = "toy-follow"',
        'planner = "toy-folow"',
        r"defaults\.planner: unknown planner 'toy-folow'; did you mean 'toy-follow'\?",
    ),
    "incompatible": (
        'planner = "toy-follow"',
        'planner = "toy-needs-goals"',
        r"conditions\.near\+tight: planner 'toy-needs-goals' needs 'prediction:goal_probs', "
        r"which predictor 'toy-cv' does not provide",
    ),
    "unknown component parameter": (
        "length = 6.0",
        "lenght = 6.0",
        r"toy\.toml:\d+: world\.lenght: unknown key; did you mean 'length'\?",
    ),
    "schedule faster than simulator": (
        "sensor_rate = 10.0",
        "sensor_rate = 100.0",
        r"schedule\.sensor_rate: must be <= the simulator step rate 20 Hz, got 100",
    ),
    "unknown trait": (
        "speed = { dist",
        "sped = { dist",
        r"participants\.traits\.sped: simulator 'toy-walker' has no trait 'sped'; "
        r"did you mean 'speed'\?",
    ),
    "toml syntax": ("count = 4", "count = = 4", r"TOML syntax error: .*line \d+"),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_bad_study_exits_2_naming_the_key(case, toy_text, write_study, tmp_path, capsys):
    old, new, pattern = CASES[case]
    path = write_study(_broken(toy_text, old, new), "toy.toml")
    out = tmp_path / "run"
    for command in (["validate", str(path)], ["run", str(path), "--out", str(out)]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert re.search(pattern, " ".join(err.split())), err
    assert not out.exists()


def test_line_number_points_at_the_key(toy_text, write_study, capsys):
    text = _broken(toy_text, "count = 4", "count = 0")
    path = write_study(text, "toy.toml")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("count = 0"))
    assert f"toy.toml:{line}: participants.count: must be >= 1, got 0" in err


def test_all_problems_reported_together(toy_text, write_study, capsys):
    # The file's shape is checked first, then names and parameters: each stage lists all.
    text = _broken(toy_text, "count = 4", "count = 0")
    text = _broken(text, "max_time = 20.0", "max_time = -1.0")
    assert main(["validate", str(write_study(text))]) == 2
    err = capsys.readouterr().err
    assert "participants.count: must be >= 1" in err and "schedule.max_time: must be > 0" in err
    text = _broken(toy_text, "length = 6.0", "length = -1.0")
    text = _broken(text, 'planner = "toy-follow"', 'planner = "toy-folow"')
    assert main(["validate", str(write_study(text, "second.toml"))]) == 2
    err = capsys.readouterr().err
    assert "world.length: must be > 0" in err and "unknown planner 'toy-folow'" in err


def test_missing_file_is_bad_input(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read study file" in capsys.readouterr().err


def test_predictor_without_estimator_is_rejected(toy_text, write_study, capsys):
    text = toy_text.replace('estimator = "toy-kf"\n', "", 1)
    text = text.split("[factors.estimator]")[0] + "[participants]" + text.split("[participants]")[1]
    assert main(["validate", str(write_study(text))]) == 2
    assert "predictor 'toy-cv' predicts from estimates, but the condition has no estimator" in (
        " ".join(capsys.readouterr().err.split())
    )


def test_brackets_in_messages_survive(toy_text, write_study, capsys):
    text = toy_text.replace('planner = "toy-follow"\n', "", 1)
    text = text.replace("near = { planner = { gap = 0.5 } }", "near = { predictor = 'toy-cv' }")
    text = text.replace("far = { planner = { gap = 1.5 } }", "far = { predictor = 'toy-cv' }")
    assert main(["validate", str(write_study(text))]) == 2
    assert "in the condition or in [defaults])" in capsys.readouterr().err


def test_list_parameters_take_no_scalar_bounds():
    from hristudy.core.params import param

    with pytest.raises(TypeError, match="bounds apply to numbers"):
        param([1.0], ge=0, doc="a list")


def test_omitted_combinations_are_not_crossed(toy_text, plugins):
    from hristudy.core.study.resolve import resolve_study

    text = 'omit = [{ gap = "far", estimator = "loose" }]\n' + toy_text
    plan = resolve_study(text, plugins=plugins)
    assert [c.name for c in plan.conditions] == ["near+tight", "near+loose", "far+tight"]


def test_omit_names_unknown_levels(toy_text, write_study, capsys):
    text = 'omit = [{ gap = "farr" }]\n' + toy_text
    assert main(["validate", str(write_study(text))]) == 2
    assert "omit.0.gap: factor 'gap' has no level 'farr'; did you mean 'far'?" in (
        capsys.readouterr().err
    )
