"""Console, markdown and record renderings."""

from __future__ import annotations

import json

import pytest
from rich.console import Console

from hristudy.core.analysis import run_analyses, to_markdown, to_records, to_rich
from hristudy.core.analysis.fmt import fmt_bounded, fmt_df, fmt_est, fmt_p, p_phrase


def test_apa_number_formats():
    assert fmt_p(0.0451) == ".045" and fmt_p(0.0004) == "< .001" and fmt_p(0.9999) == "> .999"
    assert p_phrase(0.0004) == "p < .001" and p_phrase(0.045) == "p = .045"
    assert fmt_bounded(0.1423) == ".14" and fmt_bounded(-0.5) == "-.50"
    assert fmt_df(40.0) == "40" and fmt_df(30.4012) == "30.40"
    assert fmt_est(0.00312) == "0.0031" and fmt_est(12.345) == "12.35"


@pytest.fixture
def results(make_table):
    t = make_table(n=12, conditions=("a", "b", "c"), effects={"c": 1.5}, seed=2)
    return run_analyses(
        [
            {
                "type": "rm_anova",
                "metric": "score",
                "title": "Score",
                "reported": {"F": 3.364, "p": 0.045, "df1": 2, "df2": 40, "eps": "n.r."},
            },
            {"type": "posthoc", "metric": "score"},
            {"type": "descriptives", "metric": "nope"},
        ],
        t,
    )


def _text(renderable) -> str:
    console = Console(record=True, width=160, color_system=None)
    console.print(renderable)
    return console.export_text()


def test_rich_has_table_apa_marks_and_paper_values(results):
    text = _text(to_rich(results[0]))
    aov = results[0].tables["anova"].iloc[0]
    assert aov.significant
    apa = f"F(2, 22) = {aov.F:.2f}, p "
    assert apa in text and "eta_p^2 = ." in text
    assert "condition: F(2, 22)" in results[0].apa[0]
    assert text.count("*") >= 2 and "* p < .05" in text
    assert "paper vs ours" in text and "3.36" in text and "n.r." in text
    assert "match nothing of ours" in text  # 'eps' is not one of our keys
    assert "failed: analyses[2]" in _text(to_rich(results[2]))


def test_markdown(results):
    md = to_markdown(results)
    assert "### Score" in md and "| effect | df1 | df2 | F | p |" in md
    assert "- condition: F(2, 22)" in md
    assert "**Failed:** analyses[2]" in md
    assert "> Note: n = 12 participants with complete cells." in md


def test_records_are_flat_and_json_ready(results):
    records = to_records(results)
    json.dumps(records, allow_nan=False)
    anova = [r for r in records if r["table"] == "anova"]
    assert anova[0]["F"] == pytest.approx(results[0].tables["anova"].F[0])
    assert {"analysis", "title", "kind", "table"} <= set(anova[0])
    assert any(r["table"] == "apa" for r in records)
    assert [r["quantity"] for r in records if r["table"] == "reported"] == [
        "F",
        "p",
        "df1",
        "df2",
        "eps",
    ]
    assert any(r["table"] == "error" and r["analysis"] == 2 for r in records)
    assert len({r["analysis"] for r in records if r["table"] == "posthoc"}) == 1
