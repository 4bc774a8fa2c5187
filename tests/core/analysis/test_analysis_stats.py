"""Every statistic against an independent implementation (pingouin) or a textbook, to 1e-6."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hristudy.core.analysis import run_analysis

pg = pytest.importorskip("pingouin")

# pingouin itself uses a pandas keyword that pandas 3.1 deprecates
pytestmark = pytest.mark.filterwarnings("ignore:The inplace keyword")

TOL = 1e-6

# Field (2013), Discovering Statistics Using IBM SPSS Statistics, 4th ed., ch. 13: Bushtucker
# trial, time to retch (s) of 8 celebrities eating 4 foods.
FIELD = np.array(
    [[8, 7, 1, 6], [9, 5, 2, 5], [6, 2, 3, 8], [5, 3, 1, 9],
     [8, 4, 5, 8], [7, 5, 6, 7], [10, 2, 7, 2], [12, 6, 8, 1]],
    dtype=float,
)  # fmt: skip
FOODS = ["stick_insect", "kangaroo_testicle", "fish_eye", "witchetty_grub"]


def _wide_table(values: np.ndarray, levels: list[str], metric: str = "score") -> pd.DataFrame:
    return pd.DataFrame(
        [
            {
                "participant": i,
                "condition": levels[j],
                "order": j,
                "trial": 0,
                "excluded": "",
                "series_file": "",
                metric: values[i, j],
            }
            for i in range(values.shape[0])
            for j in range(values.shape[1])
        ]
    )


def _cells(table: pd.DataFrame, within: list[str], metric: str = "score") -> pd.DataFrame:
    return table.groupby(["participant", *within], as_index=False)[metric].mean()


def _nonspherical(seed: int, n: int = 14) -> pd.DataFrame:
    """Three conditions with very unequal variances of their differences."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 1, (n, 1))
    values = base + rng.normal(0, 1, (n, 3)) * np.array([0.2, 1.0, 3.0]) + [0, 0.3, 1.2]
    return _wide_table(values, ["a", "b", "c"])


def test_field_textbook_rm_anova():
    t = _wide_table(FIELD, FOODS, "retch")
    r = run_analysis({"type": "rm_anova", "metric": "retch"}, t)
    a = r.tables["anova"].iloc[0]
    s = r.tables["sphericity"].iloc[0]
    # published: F(3, 21) = 3.79, p = .026; Mauchly W = .136, chi2(5) = 11.41, p = .047;
    # Greenhouse-Geisser eps = .533, F(1.60, 11.19), p = .063
    assert (a.df1, a.df2) == (3, 21)
    assert round(a.F, 2) == 3.79 and round(a.p, 3) == 0.026
    assert round(s.W, 3) == 0.136 and round(s.chi2, 2) == 11.41 and s.df == 5
    assert round(s.p, 3) == 0.047
    assert round(a.eps_GG, 3) == 0.533 and round(a.df1_GG, 2) == 1.60
    assert round(a.df2_GG, 2) == 11.19 and round(a.p_GG, 3) == 0.063
    assert a.corrected and not a.significant
    # exact values from the sums of squares: SS_food = 83.125, SS_error = 153.375
    assert pytest.approx((83.125 / 3) / (153.375 / 21), abs=TOL) == a.F
    assert a.eta_p2 == pytest.approx(83.125 / (83.125 + 153.375), abs=TOL)
    assert "F(1.60, 11.19) = 3.79, p = .063, eta_p^2 = .35" in r.apa[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_way_rm_anova_matches_pingouin(seed):
    t = _nonspherical(seed)
    r = run_analysis({"type": "rm_anova", "metric": "score", "sphericity": "auto"}, t)
    ours = r.tables["anova"].iloc[0]
    ref = pg.rm_anova(
        t,
        dv="score",
        within="condition",
        subject="participant",
        correction=True,
        detailed=True,
        effsize="np2",
    )
    assert pytest.approx(ref.F[0], abs=TOL) == ours.F
    assert ours.df1 == ref.DF[0] and ours.df2 == ref.DF[1]
    assert ours.p == pytest.approx(ref.p_unc[0], abs=TOL)
    assert ours.eta_p2 == pytest.approx(ref.np2[0], abs=TOL)
    assert ours.eps_GG == pytest.approx(ref.eps[0], abs=TOL)
    assert ours.p_GG == pytest.approx(ref.p_GG_corr[0], abs=TOL)
    sph = pg.sphericity(t, dv="score", within="condition", subject="participant")
    ms = r.tables["sphericity"].iloc[0]
    assert pytest.approx(sph.W, abs=TOL) == ms.W
    assert ms.chi2 == pytest.approx(sph.chi2, abs=TOL)
    assert ms.df == sph.dof
    assert ms.p == pytest.approx(sph.pval, abs=TOL)
    assert ours.corrected == (not sph.spher)
    assert ours.eps_GG == pytest.approx(
        pg.epsilon(t, dv="score", within="condition", subject="participant"), abs=TOL
    )


@pytest.mark.parametrize(("levels_b", "seed"), [(2, 0), (3, 1), (3, 4)])
def test_two_way_rm_anova_matches_pingouin(levels_b, seed, make_table):
    conds = [f"{a}{b}" for a in "xyz" for b in "pqr"[:levels_b]]
    factors = {"alg": {c: c[0] for c in conds}, "load": {c: c[1] for c in conds}}
    effects = {c: 0.4 * (c[0] == "z") + 0.3 * (c == "yq") for c in conds}
    t = make_table(n=10, conditions=conds, trials=2, effects=effects, seed=seed, factors=factors)
    r = run_analysis(
        {
            "type": "rm_anova",
            "metric": "score",
            "within": ["alg", "load"],
            "sphericity": "greenhouse-geisser",
        },
        t,
    )
    ours = r.tables["anova"].set_index("effect")
    ref = pg.rm_anova(
        _cells(t, ["alg", "load"]),
        dv="score",
        within=["alg", "load"],
        subject="participant",
        effsize="np2",
    ).set_index("Source")
    ref.index = ["alg", "load", "alg:load"]
    sph = r.tables["sphericity"].set_index("effect")
    for effect in ref.index:
        o, e = ours.loc[effect], ref.loc[effect]
        assert pytest.approx(e.F, abs=TOL) == o.F
        assert (o.df1, o.df2) == (e.ddof1, e.ddof2)
        assert o.p == pytest.approx(e.p_unc, abs=TOL)
        assert o.eta_p2 == pytest.approx(e.np2, abs=TOL)
        assert o.eps_GG == pytest.approx(e.eps, abs=TOL)
        assert o.p_GG == pytest.approx(e.p_GG_corr, abs=TOL)
        if o.df1 > 1:
            assert sph.loc[effect, "W"] == pytest.approx(e.W_spher, abs=TOL)
            assert sph.loc[effect, "p"] == pytest.approx(e.p_spher, abs=TOL)


@pytest.mark.parametrize("correction", ["holm", "bonferroni"])
def test_posthoc_matches_pingouin(correction, make_table):
    t = make_table(n=15, conditions=("a", "b", "c", "d"), effects={"c": 0.8, "d": 0.3}, seed=3)
    r = run_analysis({"type": "posthoc", "metric": "score", "correction": correction}, t)
    ours = r.tables["posthoc"].set_index(["A", "B"])
    cells = _cells(t, ["condition"])
    ref = pg.pairwise_tests(
        cells,
        dv="score",
        within="condition",
        subject="participant",
        padjust={"holm": "holm", "bonferroni": "bonf"}[correction],
    ).set_index(["A", "B"])
    assert len(ours) == len(ref) == 6
    wide = cells.pivot(index="participant", columns="condition", values="score")
    for (a, b), e in ref.iterrows():
        o = ours.loc[(a, b)]
        assert o.t == pytest.approx(e["T"], abs=TOL)
        assert o.df == pytest.approx(e["dof"], abs=TOL)
        assert o.p_unc == pytest.approx(e["p_unc"], abs=TOL)
        assert o.p_corr == pytest.approx(e["p_corr"], abs=TOL)
        # pingouin rounds its CI to 2 decimals; scipy's interval is exact
        lo, hi = stats.ttest_rel(wide[a], wide[b]).confidence_interval(0.95)
        assert (o.CI_low, o.CI_high) == (pytest.approx(lo, abs=TOL), pytest.approx(hi, abs=TOL))
        d = wide[a] - wide[b]
        assert o.M_diff == pytest.approx(d.mean(), abs=TOL)
        assert o.d_z == pytest.approx(d.mean() / d.std(ddof=1), abs=TOL)
        assert o.d_z == pytest.approx(e["T"] / np.sqrt(len(d)), abs=TOL)
        assert o.significant == (e["p_corr"] < 0.05)


def test_paired_t_levels_matches_pingouin(make_table):
    t = make_table(n=16, conditions=("base", "new"), effects={"new": 0.6}, seed=5)
    r = run_analysis({"type": "paired_t", "metric": "score", "levels": ["base", "new"]}, t)
    o = r.tables["paired_t"].iloc[0]
    wide = _cells(t, ["condition"]).pivot(index="participant", columns="condition", values="score")
    ref = pg.ttest(wide["new"], wide["base"], paired=True)
    assert o.t == pytest.approx(ref["T"].iloc[0], abs=TOL)
    assert o.df == pytest.approx(ref["dof"].iloc[0], abs=TOL)
    assert o.p == pytest.approx(ref["p_val"].iloc[0], abs=TOL)
    lo, hi = stats.ttest_rel(wide["new"], wide["base"]).confidence_interval(0.95)
    assert o.CI_low == pytest.approx(lo, abs=TOL) and o.CI_high == pytest.approx(hi, abs=TOL)
    d = wide["new"] - wide["base"]
    assert o.d_z == pytest.approx(d.mean() / d.std(ddof=1), abs=TOL)
    assert r.apa[0].startswith("new - base: M_diff = ")


@pytest.mark.parametrize("alternative", ["two-sided", "greater"])
def test_paired_t_blocks_matches_pingouin(alternative, make_table):
    t = make_table(n=12, conditions=("a", "b"), trials=6, trial_slope={"a": -0.3}, seed=8)
    r = run_analysis(
        {
            "type": "paired_t",
            "metric": "score",
            "blocks": [[0, 1], [-2, -1]],
            "alternative": alternative,
        },
        t,
    )
    table = r.tables["paired_t"].set_index("comparison")
    for cond in ("a", "b"):
        part = t[t.condition == cond]
        first = part[part.trial.isin([0, 1])].groupby("participant").score.mean()
        last = part[part.trial.isin([4, 5])].groupby("participant").score.mean()
        ref = pg.ttest(last, first, paired=True, alternative=alternative)
        o = table.loc[cond]
        assert o.t == pytest.approx(ref["T"].iloc[0], abs=TOL)
        assert o.p == pytest.approx(ref["p_val"].iloc[0], abs=TOL)
        assert o.M_first == pytest.approx(first.mean(), abs=TOL)
        assert o.M_second == pytest.approx(last.mean(), abs=TOL)


@pytest.mark.parametrize("seed", [0, 1])
def test_wilcoxon_matches_pingouin(seed, make_table):
    t = make_table(n=14, conditions=("a", "b"), effects={"b": 0.5}, seed=seed)
    r = run_analysis({"type": "wilcoxon", "metric": "score", "levels": ["a", "b"]}, t)
    o = r.tables["wilcoxon"].iloc[0]
    wide = _cells(t, ["condition"]).pivot(index="participant", columns="condition", values="score")
    ref = pg.wilcoxon(wide["b"], wide["a"])
    assert pytest.approx(ref["W_val"].iloc[0], abs=TOL) == o.W
    assert o.p == pytest.approx(ref["p_val"].iloc[0], abs=TOL)
    assert o.r_rb == pytest.approx(ref["RBC"].iloc[0], abs=TOL)
    assert o.Mdn_diff == pytest.approx(np.median(wide["b"] - wide["a"]), abs=TOL)


def test_wilcoxon_textbook_rank_biserial():
    # differences 1..8 with signs + + - + + + - +: R+ = 1+2+4+5+6+8 = 26, R- = 3+7 = 10
    d = np.array([1, 2, -3, 4, 5, 6, -7, 8], float)
    values = np.column_stack([np.zeros(8), d])
    r = run_analysis(
        {"type": "wilcoxon", "metric": "score", "levels": ["a", "b"]},
        _wide_table(values, ["a", "b"]),
    )
    o = r.tables["wilcoxon"].iloc[0]
    assert o.W == 10
    assert o.r_rb == pytest.approx((26 - 10) / 36, abs=TOL)
    assert o.p == pytest.approx(stats.wilcoxon(d).pvalue, abs=TOL)


def test_descriptives_textbook():
    x = np.array([2, 4, 4, 4, 5, 5, 7, 9], float)  # M = 5, SD = sqrt(32 / 7)
    values = np.column_stack([x, x * 2])
    r = run_analysis({"type": "descriptives", "metric": "score"}, _wide_table(values, ["a", "b"]))
    a = r.tables["descriptives"].set_index("cell").loc["a"]
    sd = np.sqrt(32 / 7)
    half = 2.364624251592785 * sd / np.sqrt(8)  # t(.975, 7)
    assert (a.n, a.M) == (8, pytest.approx(5.0, abs=TOL))
    assert pytest.approx(sd, abs=TOL) == a.SD
    assert pytest.approx(sd / np.sqrt(8), abs=TOL) == a.SE
    assert a.CI_low == pytest.approx(5 - half, abs=TOL)
    assert a.CI_high == pytest.approx(5 + half, abs=TOL)
    assert r.apa[0] == "a: M = 5.00, SD = 2.14, 95% CI [3.21, 6.79], n = 8"


def test_descriptives_collapse_trials_per_participant(make_table):
    t = make_table(n=6, conditions=("a", "b"), trials=4, seed=2)
    r = run_analysis({"type": "descriptives", "metric": "score", "aggregate": "median"}, t)
    ref = t.groupby(["condition", "participant"]).score.median().groupby("condition")
    ours = r.tables["descriptives"].set_index("cell")
    for cond, group in ref:
        assert ours.loc[cond, "M"] == pytest.approx(group.mean(), abs=TOL)
        assert ours.loc[cond, "SD"] == pytest.approx(group.std(ddof=1), abs=TOL)
        assert ours.loc[cond, "n"] == 6


def test_mixed_model_balanced_equals_rm_anova(make_table):
    # Balanced one-way design, random intercept: GLS = OLS, so the fixed effects are the cell
    # mean differences, SE = sqrt(2 MS_error / n), and Wald chi2 / df = the rm-ANOVA F.
    t = make_table(
        n=12, conditions=("a", "b", "c"), effects={"b": 0.5, "c": 1.0}, seed=4, subject_sd=1.5
    )
    r = run_analysis({"type": "mixed_model", "formula": "score ~ condition"}, t)
    cells = _cells(t, ["condition"])
    aov = pg.rm_anova(cells, dv="score", within="condition", subject="participant", detailed=True)
    ms_error = aov.MS[1]
    means = cells.groupby("condition").score.mean()
    coef = r.tables["coefficients"].set_index("term")
    assert coef.loc["Intercept", "b"] == pytest.approx(means["a"], abs=TOL)
    for c in ("b", "c"):
        row = coef.loc[f"condition[T.{c}]"]
        assert row.b == pytest.approx(means[c] - means["a"], abs=TOL)
        assert pytest.approx(np.sqrt(2 * ms_error / 12), abs=TOL) == row.SE
        assert row.z == pytest.approx(row.b / row.SE, abs=TOL)
        assert row.p == pytest.approx(2 * stats.norm.sf(abs(row.z)), abs=TOL)
        q = stats.norm.ppf(0.975)
        assert row.CI_low == pytest.approx(row.b - q * row.SE, abs=TOL)
    wald = r.tables["wald"].set_index("term").loc["condition"]
    assert wald.df == 2
    assert wald.chi2 / 2 == pytest.approx(aov.F[0], abs=TOL)
    assert wald.p == pytest.approx(stats.chi2.sf(wald.chi2, 2), abs=TOL)
    assert any(line.startswith("condition: Wald chi2(2) = ") for line in r.apa)
    assert not any(" F(" in line for line in r.apa)


def test_mixed_model_trial_level_and_interaction(make_table):
    conds = ["xp", "xq", "yp", "yq"]
    factors = {"alg": {c: c[0] for c in conds}, "col": {c: c[1] for c in conds}}
    t = make_table(
        n=10,
        conditions=conds,
        trials=3,
        factors=factors,
        seed=1,
        effects={"yq": 1.0},
        trial_slope={c: 0.2 for c in conds},
    )
    r = run_analysis(
        {"type": "mixed_model", "formula": "score ~ alg * col + trial", "aggregate": "none"}, t
    )
    assert r.error is None
    assert set(r.tables["wald"].term) == {"Intercept", "alg", "col", "alg:col", "trial"}
    assert r.values["trial:b"] == pytest.approx(
        r.tables["coefficients"].set_index("term").loc["trial", "b"]
    )
    assert any("observations of 10 participants" in n for n in r.notes)
    assert any("C(x, Sum)" in n for n in r.notes)


def test_percent_change_textbook():
    # participant 0: 10 -> 5 (-50 %), participant 1: 20 -> 15 (-25 %)
    rows = []
    for p, (first, last) in enumerate([(10.0, 5.0), (20.0, 15.0)]):
        for trial, v in enumerate([first, 99.0, last]):
            rows.append(
                {
                    "participant": p,
                    "condition": "a",
                    "order": 0,
                    "trial": trial,
                    "excluded": "",
                    "series_file": "",
                    "cost": v,
                }
            )
    r = run_analysis(
        {"type": "percent_change", "metric": "cost", "blocks": [[0], [-1]]}, pd.DataFrame(rows)
    )
    o = r.tables["percent_change"].iloc[0]
    assert o.M_first == 15 and o.M_second == 10
    assert o["pct_change"] == pytest.approx(100 * (10 - 15) / 15, abs=TOL)
    assert o.M_pct == pytest.approx(-37.5, abs=TOL)
    assert o.SD_pct == pytest.approx(np.std([-50, -25], ddof=1), abs=TOL)


def test_fraction_in_band_textbook():
    series = {
        "p0a": np.array([0.0, 1.0, 2.0, 3.0, 4.0]),  # in [1, 3]: 3/5, above 1/5, below 1/5
        "p1a": np.array([2.0, 2.0, 2.0, 5.0, np.nan]),  # 3/4 in, 1/4 above (NaN left out)
        "p0b": np.array([5.0, 5.0, 5.0, 5.0, 5.0]),
        "p1b": np.array([1.0, 3.0, 0.0, 0.0, 0.0]),
    }
    rows = [
        {
            "participant": p,
            "condition": c,
            "order": 0,
            "trial": 0,
            "excluded": "",
            "series_file": f"p{p}{c}",
        }
        for p in (0, 1)
        for c in ("a", "b")
    ]

    def load(name):
        return {"t": np.arange(5) * 0.1, "gap": series[name]}

    r = run_analysis(
        {"type": "fraction_in_band", "series": "gap", "band": [1, 3]}, pd.DataFrame(rows), load
    )
    band = r.tables["band"].set_index("cell")
    assert band.loc["a", "M_in"] == pytest.approx((0.6 + 0.75) / 2, abs=TOL)
    assert band.loc["a", "SD_in"] == pytest.approx(np.std([0.6, 0.75], ddof=1), abs=TOL)
    assert band.loc["a", "M_above"] == pytest.approx((0.2 + 0.25) / 2, abs=TOL)
    assert band.loc["a", "M_below"] == pytest.approx(0.1, abs=TOL)
    assert band.loc["b", "M_in"] == pytest.approx(0.2, abs=TOL)
    assert band.loc["b", "M_below"] == pytest.approx(0.3, abs=TOL)
    windowed = run_analysis(
        {"type": "fraction_in_band", "series": "gap", "band": [1, 3], "window": [0.05, 0.35]},
        pd.DataFrame(rows),
        load,
    )
    assert windowed.tables["band"].set_index("cell").loc["a", "M_in"] == pytest.approx(
        (1.0 + 2 / 3) / 2, abs=TOL
    )
