"""The study's statistics on synthetic logs whose truth is known."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from services.study.analysis import (
    CLAIMS,
    PaperClaim,
    Rate,
    block_means,
    ensemble_curve,
    evaluate_claims,
    load_episodes,
    mean_ci,
    write_claims,
)
from services.study.figures import draw_all

COLUMNS = ["experiment", "trial", "episode", "kicker_cell", "receiver_cell", "outcome", "pass", "shot", "reward",
           "cycles"] + [f"wk{j}" for j in range(1, 6)] + [f"wr{j}" for j in range(1, 6)]


def synth(path: Path, n: int = 400, trials: int = 6, learn: bool = True, seed: int = 0) -> Path:
    """Logs where (if ``learn``) pass and score rates rise like the paper's Exp 1 and Exp 4 beats Exp 3."""
    rng = np.random.default_rng(seed)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for exp in (1, 2, 3, 4):
            for t in range(trials):
                wk, wr = rng.uniform(10, 30, 5), rng.uniform(10, 30, 5)
                for ep in range(n):
                    f = ep / n if learn else 0.0
                    p_pass = 0.42 + 0.36 * f
                    p_goal = 0.08 + (0.24 if exp != 3 else 0.1) * f
                    passed = rng.random() < p_pass
                    scored = passed and rng.random() < p_goal / p_pass
                    r = 100 if scored else 5 if passed else -30
                    if learn:
                        wk[4] += 0.05 if exp in (2, 4) else 0.0
                        wr[3] += 0.05 if exp == 4 else 0.0
                    kc = int(rng.integers(0, 35))
                    rc = kc if rng.random() < f else int(rng.integers(0, 35))
                    row = {"experiment": exp, "trial": t, "episode": ep, "kicker_cell": kc, "receiver_cell": rc,
                           "outcome": "GOAL" if scored else "X", "pass": int(passed), "shot": int(scored),
                           "reward": r, "cycles": 20}
                    for j in range(5):
                        row[f"wk{j + 1}"] = "" if (exp == 3 and j == 3) or (exp in (1, 3) and j == 4) else wk[j]
                        row[f"wr{j + 1}"] = "" if (exp in (3, 4) and j == 0) or (exp in (1, 3) and j == 4) else wr[j]
                    w.writerow(row)
    return path


def test_block_means_and_ci():
    assert np.allclose(block_means(np.arange(100.0), 50), [24.5, 74.5])
    m, lo, hi = mean_ci(np.array([1.0, 2.0, 3.0]))
    assert m == 2.0 and lo < 2.0 < hi
    assert mean_ci(np.array([5.0])) == (5.0, 5.0, 5.0)


def test_learning_logs_reproduce_the_rise_and_flat_logs_do_not(tmp_path):
    data = load_episodes(synth(tmp_path / "a.csv", learn=True))
    verdicts = {c.claim: c.verdict for c in evaluate_claims(data)}
    assert verdicts["exp1_pass_start"] == "reproduced"
    assert verdicts["exp1_pass_end"] == "reproduced"
    assert verdicts["exp4_kicker_w5_grows"] == "reproduced"
    assert verdicts["exp4_kicker_passes_where_receiver_runs"] == "reproduced"
    flat = load_episodes(synth(tmp_path / "b.csv", learn=False, seed=1))
    verdicts = {c.claim: c.verdict for c in evaluate_claims(flat)}
    assert verdicts["exp1_pass_end"] == "not reproduced"      # stays at 42%, paper says 78%
    assert verdicts["exp1_score_gain"] == "not reproduced"   # x1, paper x4
    assert verdicts["exp3_pass_end"] == "not reproduced"


def test_claims_csv_and_figures(tmp_path):
    data = load_episodes(synth(tmp_path / "a.csv", n=200, trials=3))
    claims = evaluate_claims(data)
    write_claims(claims, tmp_path / "claims.csv")
    with open(tmp_path / "claims.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["claim", "paper", "ours", "ci_low", "ci_high", "test", "p_value", "verdict"]
    assert {r["verdict"] for r in rows} <= {"reproduced", "not reproduced", "inconclusive"}
    assert len(rows) == 19
    paths = draw_all(data, tmp_path)
    assert [p.name for p in paths] == ["fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_ensemble_curve_band_contains_mean(tmp_path):
    data = load_episodes(synth(tmp_path / "a.csv", n=200, trials=4))
    c = ensemble_curve(data[1], "passed")
    assert len(c.x) == 4 and np.all(c.low <= c.mean) and np.all(c.mean <= c.high)


@pytest.mark.parametrize("exps", [[1], [3, 4]])
def test_partial_studies_give_their_claims_only(tmp_path, exps):
    data = {k: v for k, v in load_episodes(synth(tmp_path / "a.csv", n=100, trials=2)).items() if k in exps}
    names = {c.claim for c in evaluate_claims(data)}
    assert all(any(n.startswith(f"exp{e}") for e in exps) for n in names)


def test_claims_table_ids_are_unique_and_tests_are_checked():
    ids = [c.id for c in CLAIMS]
    assert len(ids) == len(set(ids)) == 19
    assert {c.experiments for c in CLAIMS} == {(1,), (2,), (1, 2), (3,), (3, 4), (4,)}
    with pytest.raises(ValueError, match="unknown test"):
        PaperClaim("x", "x", "greater", Rate(1, "passed", "end"), value=0.5)
    with pytest.raises(ValueError, match="needs a versus"):
        PaperClaim("x", "x", "ratio", Rate(1, "passed", "end"), value=2.0)


def test_difference_ci_is_welch_t_interval():
    a, b = np.array([0.5, 0.6, 0.7, 0.65]), np.array([0.3, 0.35, 0.2])
    d, lo, hi = mean_ci(a, versus=b)
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert d == pytest.approx(a.mean() - b.mean()) and (lo, hi) == (ci.low, ci.high)
    assert mean_ci(np.array([1.0, 1.0]), versus=np.array([0.5, 0.5])) == (0.5, 0.5, 0.5)
    assert np.isnan(mean_ci(np.array([1.0]), versus=b)[1])


def test_a_ratio_over_a_mean_near_zero_is_inconclusive_not_reproduced():
    """Exp 4 / Exp 3 expected reward with Exp 3's mean reward about 0 (30 Trilearn trials): the
    bootstrap resamples whose denominator happened to be positive gave an interval [2.7, 427] that
    held the paper's x3, and the claim read "reproduced" with an undefined ratio."""
    from services.study.analysis import _ratio

    claim = PaperClaim("r", "x3", "ratio", Rate(1, "reward", "end"), Rate(3, "reward", "end"), value=3.0,
                       paired=False)
    rng = np.random.default_rng(1)
    num = rng.normal(5.0, 6.0, 30)
    den = rng.normal(0.0, 5.0, 30)
    den -= den.mean() + 0.01           # the mean just below 0
    c = _ratio(claim, num, den, None)
    assert c.verdict == "inconclusive" and np.isnan(c.ci_low) and "undefined" in c.test
    den += 0.3                          # the mean just above 0, yet many resamples below
    c = _ratio(claim, num, den, None)
    assert c.verdict == "inconclusive" and np.isnan(c.ci_low) and "no interval" in c.test
    c = _ratio(claim, num + 10.0, np.abs(den) + 4.0, None)   # a well-defined ratio still gets its CI
    assert np.isfinite(c.ci_low) and c.ci_low < c.ours < c.ci_high


def test_samples_equal_up_to_rounding_are_constant_not_a_degenerate_t_test():
    """Rates or weights equal up to the last bits (0.1 + 0.2 against 0.3) are one value: no t-test (scipy
    would warn of catastrophic cancellation and give a meaningless p), and a difference of zero is not
    "greater"."""
    import warnings

    from services.study import analysis

    near = np.array([0.1 + 0.2, 0.3, 0.3, 0.3])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert analysis.mean_ci(near) == (pytest.approx(0.3), pytest.approx(0.3), pytest.approx(0.3))
        lo, hi = analysis.mean_ci(near, versus=np.full(4, 0.3))[1:]
        assert lo == hi == pytest.approx(0.0, abs=1e-12)
        assert analysis._one_sided_paired(near, np.full(4, 0.3)) == 1.0      # zero difference: not greater
        assert analysis._one_sided_paired(near + 0.5, np.full(4, 0.3)) == 0.0
        assert analysis._one_sided_welch(near, np.full(3, 0.3)) == 1.0
    spread = np.array([0.30, 0.31, 0.29, 0.30])   # a real spread still gets its t-test
    assert 0.0 < analysis._one_sided_paired(spread, np.full(4, 0.3)) < 1.0
