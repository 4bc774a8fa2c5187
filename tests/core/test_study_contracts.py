"""Contracts for learning participants, per-condition worlds, groups, task state, artifacts.

Each test runs a small study of the toy plugin end to end through the CLI (or resolves it)
and checks one point of the contract on what lands in the run folder.
"""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hristudy.core.analysis import run_analysis
from hristudy.core.cli import main
from hristudy.core.study.resolve import StudyError, resolve_study

BASE = """
[study]
name = "contracts"
seed = 11
trials = {trials}

[world]
name = "{world}"
length = 3.0
{world_extra}

[schedule]
sensor_rate = 10.0
control_rate = 2.0
max_time = 8.0

[defaults]
estimator = "toy-kf"
predictor = "toy-cv"
planner = "toy-follow"
"""


def _study(
    body: str,
    *,
    trials: int = 3,
    world: str = "toy-walker",
    world_extra: str = "",
    metrics: str = '["toy_gap"]',
) -> str:
    head = f"metrics = {metrics}\n" if metrics else ""
    return head + BASE.format(trials=trials, world=world, world_extra=world_extra) + body


def _run(path, out, *extra) -> int:
    return main(["run", str(path), "--out", str(out), "--no-progress", *extra])


def _table(out) -> pd.DataFrame:
    return pd.read_csv(out / "episodes.csv", keep_default_na=False)


TWO_CONDITIONS = """
[conditions.near]
planner = { gap = 0.5 }

[conditions.far]
planner = { gap = 1.5 }

[participants]
count = 2
"""


@pytest.mark.parametrize("workers", ["1", "2"])
def test_simulator_sees_every_trial_index(workers, write_study, tmp_path):
    study = write_study(_study(TWO_CONDITIONS, world_extra="practice_gain = 0.1"))
    assert _run(study, tmp_path / "run", "--workers", workers) == 0
    series = tmp_path / "run"
    table = _table(series)
    for (_, condition), rows in table.groupby(["participant", "condition"]):
        seen = [
            float(np.load(series / f)["extra.trial_seen"][0])
            for f in rows.sort_values("trial").series_file
        ]
        assert seen == [0.0, 1.0, 2.0], condition
        practice = [float(np.load(series / f)["extra.practice"][0]) for f in rows.series_file]
        order = rows["order"].iloc[0]
        assert practice == [order * 3 + trial for trial in rows.trial]


def test_practice_gives_the_same_numbers_in_every_executor(write_study, tmp_path):
    study = write_study(_study(TWO_CONDITIONS, world_extra="practice_gain = 0.1"))
    assert _run(study, tmp_path / "one", "--workers", "1") == 0
    assert _run(study, tmp_path / "two", "--workers", "2") == 0
    one = (tmp_path / "one" / "episodes.csv").read_bytes()
    assert one == (tmp_path / "two" / "episodes.csv").read_bytes()
    # practice changes the walk: the later trials are shorter
    table = _table(tmp_path / "one")
    assert (table.groupby("trial").toy_steps.mean().diff().dropna() < 0).all()


def test_learning_planner_reports_columns_and_exports(write_study, tmp_path):
    study = write_study(
        _study(TWO_CONDITIONS.replace("planner = {", 'planner = { name = "toy-learning-follow",'))
    )
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    table = _table(tmp_path / "run")
    assert (table["planner.k"] == table["trial"]).all()
    assert np.allclose(table["planner.gain"], 1.5 * 1.2 ** (table["trial"] + 1))
    exports = (
        __import__("hristudy.core.results", fromlist=["RunFolder"])
        .RunFolder(tmp_path / "run")
        .load_exports("planner")
    )
    assert len(exports) == 4  # 2 participants x 2 conditions
    for entry in exports:
        assert entry["arrays"]["gains"].shape == (3,)
        assert float(entry["arrays"]["final_gain"]) == pytest.approx(1.5 * 1.2**3)
        assert (tmp_path / "run" / "sessions" / entry["key"] / "planner.npz").is_file()


def test_learning_simulator_adapts_only_in_learn(write_study, tmp_path):
    study = write_study(_study(TWO_CONDITIONS, world="toy-habituating-walker"))
    assert _run(study, tmp_path / "run", "--workers", "1") == 0
    table = _table(tmp_path / "run")
    assert list(table.groupby("trial")["simulator.habituation"].first()) == [0.5, 0.75, 0.875]
    exports = (
        __import__("hristudy.core.results", fromlist=["RunFolder"])
        .RunFolder(tmp_path / "run")
        .load_exports("simulator")
    )
    assert {float(e["arrays"]["habituation"][0]) for e in exports} == {0.875}


def test_a_learner_column_that_clashes_with_a_metric_fails_the_session():
    # no shipped metric is named like a learner column, so the session's guard is checked alone
    from hristudy.core.session import _add_columns

    values = {"planner.k": 1.0}
    with pytest.raises(ValueError, match=r"planner\.k"):
        _add_columns(values, "planner", {"k": 2})


ARTIFACT = """
[conditions.file]
planner = {{ name = "toy-artifact-follow", gain_file = "{file}" }}

[conditions.plain]
planner = "toy-follow"

[participants]
count = 2
"""


def test_changing_an_artifact_reruns_exactly_its_sessions(write_study, tmp_path):
    gain = tmp_path / "gain.txt"
    gain.write_text("1.5\n")
    study = write_study(_study(ARTIFACT.format(file="gain.txt"), trials=1))
    out = tmp_path / "run"
    assert _run(study, out, "--workers", "1") == 0
    before = {p.name for p in (out / "sessions").iterdir()}
    first = _table(out)
    gain.write_text("1.6\n")  # one byte changed
    assert _run(study, out, "--workers", "1", "--resume") == 0
    after = {p.name for p in (out / "sessions").iterdir()}
    second = _table(out)
    kept = before & after
    assert len(after - before) == 2  # the two sessions of condition "file"
    plain = second[second.condition == "plain"].series_file.str.split("/").str[1]
    assert set(plain) <= kept
    changed = second[second.condition == "file"].series_file.str.split("/").str[1]
    assert not set(changed) & before
    assert not first.equals(second)
    manifest = json.loads((out / "manifest.json").read_text())
    assert any(a["path"] == str(gain.resolve()) for a in manifest["artifacts"])


def test_a_missing_artifact_is_a_load_time_error_at_its_key(write_study, tmp_path, capsys):
    study = write_study(_study(ARTIFACT.format(file="nowhere.txt"), trials=1))
    assert main(["validate", str(study)]) == 2
    err = capsys.readouterr().err
    assert "conditions.file.planner.gain_file" in err and "nowhere.txt" in err


LAYOUT = """
[factors.layout]
short = { world = { length = 2.0 } }
long = { world = { length = 4.0 } }

[factors.planner]
near = { name = "toy-follow", gap = 0.5 }
far = { name = "toy-follow", gap = 1.5 }

[participants]
count = 2
"""


def test_world_parameters_per_factor_level(write_study, tmp_path):
    study = write_study(_study(LAYOUT, trials=1))
    out = tmp_path / "run"
    assert _run(study, out, "--workers", "1") == 0
    resolved = json.loads((out / "resolved.json").read_text())
    worlds = {c["name"]: c["world"]["params"]["length"] for c in resolved["conditions"]}
    assert worlds == {"short+near": 2.0, "short+far": 2.0, "long+near": 4.0, "long+far": 4.0}
    table = _table(out)
    steps = table.groupby("layout").toy_steps.mean()
    assert steps["long"] > steps["short"]


def test_unknown_world_parameter_names_the_full_key_path(write_study, capsys):
    text = _study(LAYOUT.replace("length = 4.0", "lenght = 4.0"), trials=1)
    assert main(["validate", str(write_study(text))]) == 2
    err = capsys.readouterr().err
    assert "factors.layout.long.world.lenght: unknown key" in err
    assert "did you mean 'length'" in err


def test_rates_are_checked_against_each_condition_world(write_study, capsys):
    text = _study(LAYOUT.replace("length = 4.0", "length = 4.0, step = 0.2"), trials=1)
    assert main(["validate", str(write_study(text))]) == 2
    err = capsys.readouterr().err
    assert "schedule.sensor_rate: must be <=" in err and "factors.layout.long.world" in err


def test_a_condition_world_table(write_study, tmp_path):
    text = _study(
        """
[conditions.short]
world = { length = 2.0 }

[conditions.long]
world = { length = 4.0 }

[participants]
count = 1
""",
        trials=1,
    )
    plan = resolve_study(text)
    assert [s.world.params["length"] for s in plan.sessions] == [2.0, 4.0]
    assert len({s.key for s in plan.sessions}) == 2


GROUPS = """
[conditions.trained]
planner = { gap = 0.5 }

[conditions.untrained]
planner = { gap = 1.5 }

[participants]
order = "fixed"

[[participants.groups]]
name = "trained"
count = 6
conditions = ["trained"]

[[participants.groups]]
name = "untrained"
count = 6
conditions = ["untrained"]

[[analyses]]
type = "between_groups"
metric = "toy_gap"

[[analyses]]
type = "descriptives"
metric = "toy_gap"
within = "group"
"""


def test_groups_run_only_their_conditions(write_study, tmp_path, capsys):
    study = write_study(_study(GROUPS, trials=1, metrics='["toy_gap"]'))
    out = tmp_path / "run"
    assert _run(study, out, "--workers", "1") == 0
    table = _table(out)
    assert table.groupby(["participant", "condition"]).ngroups == 12  # not 24
    assert (table.group == table.condition).all()
    assert sorted(table.participant.unique()) == list(range(12))
    summary = capsys.readouterr().out
    assert "Welch" in summary and "Hedges" in summary
    assert "12 participants" in summary  # the groups' total: the file gives no count


def test_welch_matches_scipy():
    rng = np.random.default_rng(3)
    values = pd.DataFrame(
        {
            "participant": range(19),
            "group": ["a"] * 9 + ["b"] * 10,
            "condition": ["c"] * 19,
            "trial": [0] * 19,
            "excluded": [""] * 19,
            "score": np.r_[rng.normal(0, 1, 9), rng.normal(0.8, 2.0, 10)],
        }
    )
    result = run_analysis({"type": "between_groups", "metric": "score"}, values)
    row = result.tables["between_groups"].iloc[0]
    a, b = values.score[:9], values.score[9:]
    ref = stats.ttest_ind(b, a, equal_var=False)
    assert abs(row["t"] - ref.statistic) < 1e-12 and abs(row["p"] - ref.pvalue) < 1e-12
    assert abs(row["df"] - ref.df) < 1e-9
    u = stats.mannwhitneyu(b, a, alternative="two-sided")
    assert row["U"] == u.statistic and abs(row["p_U"] - u.pvalue) < 1e-12
    # Hedges' g by hand: pooled SD with J = 1 - 3 / (4 (n1 + n2) - 9)
    sp = np.sqrt((8 * a.var(ddof=1) + 9 * b.var(ddof=1)) / 17)
    assert row["g"] == pytest.approx((b.mean() - a.mean()) / sp * (1 - 3 / (4 * 19 - 9)), 1e-12)


def test_a_group_naming_an_unknown_condition(write_study, capsys):
    text = _study(
        GROUPS.replace('conditions = ["untrained"]', 'conditions = ["untrianed"]'),
        metrics='["toy_gap"]',
    )
    assert main(["validate", str(write_study(text))]) == 2
    err = capsys.readouterr().err
    assert "participants.groups.1.conditions.0: no condition 'untrianed'" in err


SCOPED = """
[conditions.a]
planner = { gap = 0.5 }

[conditions.b]
planner = { gap = 1.0 }

[conditions.c]
planner = { gap = 1.5 }

[participants]
count = 28

[[participants.exclude]]
reason = "left the study"
ids = [3, 17]

[[participants.exclude]]
reason = "tracking failure"
ids = [0, 5, 8, 21, 26]
only = ["toy_gap"]

[[analyses]]
type = "rm_anova"
metric = "toy_gap"

[[analyses]]
type = "rm_anova"
metric = "toy_steps"
"""


def test_scoped_exclusions_give_the_papers_degrees_of_freedom(write_study, tmp_path, capsys):
    text = _study(SCOPED, trials=1, metrics='["toy_gap"]')
    out = tmp_path / "run"
    assert _run(write_study(text), out, "--workers", "2") == 0
    table = _table(out)
    assert set(table[table.excluded != ""].participant) == {3, 17}
    scoped = table[table.excluded_from != ""]
    assert set(scoped.participant) == {0, 5, 8, 21, 26}
    assert json.loads(scoped.excluded_from.iloc[0]) == {"toy_gap": "tracking failure"}
    from hristudy.core.analysis import run_analysis

    gap = run_analysis({"type": "rm_anova", "metric": "toy_gap"}, table).tables
    steps = run_analysis({"type": "rm_anova", "metric": "toy_steps"}, table).tables
    first = next(iter(gap.values())).iloc[0]
    assert (first["df1"], first["df2"]) == (2, 40)
    first = next(iter(steps.values())).iloc[0]
    assert (first["df1"], first["df2"]) == (2, 50)


def test_task_state_and_control_period_reach_the_planner(write_study, tmp_path):
    text = _study(TWO_CONDITIONS.replace("planner = {", 'planner = { name = "toy-task-follow",'))
    out = tmp_path / "run"
    assert _run(write_study(text), out, "--workers", "1") == 0
    series = np.load(out / _table(out).series_file[0])
    assert np.all(series["info.period"] == 0.5)
    # the planner saw the task state of the step it planned at
    at = np.searchsorted(series["t"], series["ctrl_t"])
    assert np.allclose(series["info.progress"], series["task.progress"][at, 0])


def test_a_task_planner_needs_a_task_world():
    from hristudy_toy.plugin import TaskFollow, ToyExtrapolate, ToyKalman, Walker

    from hristudy.core.components import unmet_requirements

    class NoTaskWalker(Walker):
        name = "no-task-walker"
        provides = Walker.provides - {"world:task-state"}

    chosen = {"estimator": ToyKalman, "predictor": ToyExtrapolate, "planner": TaskFollow}
    assert not unmet_requirements({"simulator": Walker, **chosen})
    (problem,) = unmet_requirements({"simulator": NoTaskWalker, **chosen})
    assert "needs 'world:task-state'" in problem


def test_a_planner_step_that_disagrees_with_the_schedule(write_study, capsys):
    text = _study(
        TWO_CONDITIONS.replace(
            "planner = {", 'planner = { name = "toy-stepped-follow", step = 0.25,'
        )
    )
    with pytest.raises(StudyError) as info:
        resolve_study(text)
    message = str(info.value)
    assert "conditions.near.planner: step = 0.25 s but the control period is 0.5 s" in message


def test_a_study_file_cannot_import_an_arbitrary_module(write_study, tmp_path, capsys, monkeypatch):
    marker = tmp_path / "ran"
    (tmp_path / "evil.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    text = _study(TWO_CONDITIONS).replace("[study]\n", '[study]\nplugins = ["evil"]\n', 1)
    assert main(["validate", str(write_study(text))]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "study.plugins.0: 'evil' is not an installed hristudy plugin" in err
    assert "--plugin evil" in err
    assert not marker.exists()  # its code never ran


def test_a_study_may_name_an_installed_plugin_by_entry_point(write_study, capsys):
    text = _study(TWO_CONDITIONS).replace("[study]\n", '[study]\nplugins = ["toy"]\n', 1)
    assert main(["validate", str(write_study(text))]) == 0


def test_learning_and_practising_toy_components_pass_the_kit():
    from hristudy_toy.plugin import (
        ArtifactFollow,
        HabituatingWalker,
        LearningFollow,
        SteppedFollow,
        TaskFollow,
        Walker,
    )

    from hristudy.core.testing import check_component

    check_component(Walker, params={"practice_gain": 0.1})
    for cls in (HabituatingWalker, LearningFollow, ArtifactFollow, SteppedFollow, TaskFollow):
        check_component(cls)


def test_a_required_artifact_parameter_is_found():
    from hristudy.core.params import Artifact, ParamSchema, artifact_params, param

    class Params(ParamSchema):
        optional: Artifact | None = param(None, doc="an optional file")
        required: Artifact = param("weights.npz", doc="a file with a default")
        other: int = param(1, ge=0, doc="not a file")

    assert artifact_params(Params) == ["optional", "required"]


def test_a_run_whose_analysis_fails_exits_non_zero(write_study, tmp_path, capsys):
    text = _study(
        TWO_CONDITIONS.replace("count = 2", "count = 1")
        + '\n[[analyses]]\ntype = "rm_anova"\nmetric = "toy_gap"\n',  # needs 3 participants
        trials=1,
    )
    out = tmp_path / "run"
    assert _run(write_study(text), out, "--workers", "1") == 1
    err = " ".join(capsys.readouterr().err.split())
    assert "1 of 1 analyses failed" in err
    assert (out / "summary.txt").is_file()  # the run itself is complete
    assert main(["report", str(out)]) == 1


def test_a_study_plan_is_plain_data():
    import pickle

    plan = resolve_study(_study(TWO_CONDITIONS))
    again = pickle.loads(pickle.dumps(plan))  # no live plugin manager inside
    assert again.plugin_key == plan.plugin_key
    assert again.plugins is plan.plugins  # found again in this process by its key
    assert again.plugins.registry.get("planner", "toy-follow")
