"""The study's statistics: block curves with confidence bands and the paper's claims as tests.

Input is the study's ``episodes.csv`` (columns of the training issue).  Everything here is pure:
numbers in, numbers out; :mod:`services.study.figures` draws them and :mod:`services.study.reproduce` runs it.

Conventions
-----------
- Rates are per episode: *pass* = the pass was received, *score* = the shot scored (``shot`` = 1),
  *reward* = the common reward.  Curves are averages over blocks of 50 episodes, per trial, then the
  ensemble mean over trials with a 95% t-interval across trials (trials are the independent units).
- "Start" is the first block (episodes 1-50), "end" the last 250 episodes; comparisons between
  experiments use the last 500 episodes, as the issue suggests.  With shorter runs the windows shrink to
  a quarter of the run (at least one block).
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from services.learning.cells import CELL_CENTRES

BLOCK = 50
WEIGHT_COLUMNS = {"kicker": [f"wk{j}" for j in range(1, 6)], "receiver": [f"wr{j}" for j in range(1, 6)]}
VERDICTS = ("reproduced", "not reproduced", "inconclusive")
ALPHA = 0.05


@dataclass
class Trial:
    """One (experiment, trial) run as arrays indexed by episode order."""

    experiment: int
    trial: int
    episode: np.ndarray
    passed: np.ndarray
    scored: np.ndarray
    reward: np.ndarray
    kicker_cell: np.ndarray
    receiver_cell: np.ndarray
    weights: dict[str, np.ndarray] = field(default_factory=dict)  # role -> (episodes, 5), NaN if unused
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.episode)


def _float(v: str) -> float:
    return float(v) if v not in ("", None) else math.nan


warnings.filterwarnings("ignore", message="Precision loss occurred", category=RuntimeWarning)


def load_episodes(path: Path) -> dict[int, list[Trial]]:
    """Read ``episodes.csv`` into {experiment: [Trial, ...]} (trials sorted, episodes in order)."""
    rows: dict[tuple[int, int], list[dict]] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            rows.setdefault((int(row["experiment"]), int(row["trial"])), []).append(row)
    out: dict[int, list[Trial]] = {}
    for (exp, trial), rs in sorted(rows.items()):
        rs.sort(key=lambda r: int(r["episode"]))
        weights = {role: np.array([[_float(r.get(c, "")) for c in cols] for r in rs]).reshape(len(rs), 5)
                   for role, cols in WEIGHT_COLUMNS.items()}
        extra = {}
        for col in ("receiver_start_cell", "cycles"):
            if rs and col in rs[0]:
                extra[col] = np.array([_float(r[col]) for r in rs])
        out.setdefault(exp, []).append(Trial(
            experiment=exp, trial=trial,
            episode=np.array([int(r["episode"]) for r in rs]),
            passed=np.array([_float(r["pass"]) for r in rs]),
            scored=np.array([_float(r["shot"]) for r in rs]),
            reward=np.array([_float(r["reward"]) for r in rs]),
            kicker_cell=np.array([_float(r["kicker_cell"]) for r in rs]),
            receiver_cell=np.array([_float(r["receiver_cell"]) for r in rs]),
            weights=weights, extra=extra))
    return out


def block_means(values: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """Means over consecutive blocks of ``block`` episodes (a last partial block is dropped)."""
    nb = len(values) // block
    if nb == 0:
        return np.array([np.nanmean(values)]) if len(values) else np.array([])
    return np.nanmean(values[: nb * block].reshape(nb, block), axis=1)


def mean_ci(samples: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided t-interval of independent samples (NaN-free); a single sample has no width."""
    x = np.asarray(samples, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(np.mean(x))
    if len(x) < 2 or np.std(x) == 0:
        return m, m, m
    half = float(stats.t.ppf(0.5 + level / 2, len(x) - 1) * stats.sem(x))
    return m, m - half, m + half


@dataclass
class Curve:
    """Ensemble curve over trials: x = episode at the block's end, mean and 95% band."""

    x: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray


def ensemble_curve(trials: list[Trial], metric: str, block: int = BLOCK) -> Curve:
    per_trial = [block_means(getattr(t, metric), block) for t in trials]
    nb = min(len(b) for b in per_trial)
    mat = np.vstack([b[:nb] for b in per_trial])
    cis = [mean_ci(mat[:, i]) for i in range(nb)]
    x = (np.arange(nb) + 1) * block
    return Curve(x, np.array([c[0] for c in cis]), np.array([c[1] for c in cis]), np.array([c[2] for c in cis]))


def windows(n: int) -> tuple[slice, slice, slice]:
    """(start, end, comparison) windows for runs of ``n`` episodes (see the module docstring)."""
    quarter = max(BLOCK, n // 4) if n >= 2 * BLOCK else max(1, n // 4)
    start = slice(0, min(BLOCK, max(1, n // 4)))
    end = slice(max(0, n - min(250, quarter)), n)
    comp = slice(max(0, n - min(500, max(quarter, n // 2))), n)
    return start, end, comp


def window(n: int, which: str) -> slice:
    """The ``"start"``, ``"end"`` or ``"comp"`` window of a run of ``n`` episodes."""
    start, end, comp = windows(n)
    return {"start": start, "end": end, "comp": comp}[which]


def per_trial(trials: list[Trial], metric: str, which: str) -> np.ndarray:
    """Per-trial mean of ``metric`` over the start / end / comp window."""
    out = []
    for t in trials:
        w = window(t.n, which)
        out.append(np.nanmean(getattr(t, metric)[w]))
    return np.array(out)


def final_weights(trials: list[Trial], role: str, which: str = "end") -> np.ndarray:
    """(trials, 5) mean weights over the end (or start) window."""
    rows = []
    for t in trials:
        w = window(t.n, which)
        block = t.weights[role][w]
        rows.append(np.array([np.nanmean(c) if np.isfinite(c).any() else np.nan for c in block.T]))
    return np.vstack(rows)


# --------------------------------------------------------------------------------------
# Claims
# --------------------------------------------------------------------------------------
@dataclass
class Claim:
    claim: str
    paper: str
    ours: float
    ci_low: float
    ci_high: float
    test: str
    p_value: float
    verdict: str
    note: str = ""

    def row(self) -> dict:
        def f(v: float) -> str:
            return "" if v is None or not math.isfinite(v) else f"{v:.4g}"

        return {"claim": self.claim, "paper": self.paper, "ours": f(self.ours), "ci_low": f(self.ci_low),
                "ci_high": f(self.ci_high), "test": self.test, "p_value": f(self.p_value), "verdict": self.verdict}


def _one_sided_paired(a: np.ndarray, b: np.ndarray) -> float:
    """p-value of H1: mean(a - b) > 0 (paired t-test; sign-free cases handled)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d = d[np.isfinite(d)]
    if len(d) < 2:
        return math.nan
    if np.all(d == d[0]):
        return 0.0 if d[0] > 0 else 1.0
    return float(stats.ttest_1samp(d, 0.0, alternative="greater").pvalue)


def _one_sided_welch(a: np.ndarray, b: np.ndarray) -> float:
    """p-value of H1: mean(a) > mean(b) (Welch's t-test across trials)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if np.std(a) == 0 and np.std(b) == 0:
        return 0.0 if a.mean() > b.mean() else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def level_tolerance(paper_value: float) -> float:
    """How far outside our CI a paper's rate may lie and still count as reproduced: a quarter of the
    paper's value, at least 3 and at most 10 percentage points (8% -> 3 points, 42% -> 10 points)."""
    return min(0.10, max(0.03, 0.25 * abs(paper_value)))


def _level_claim(name: str, paper_value: float, samples: np.ndarray, tol: float | None, what: str) -> Claim:
    """A level claim ("starts near 42%"): reproduced when the paper's value is within our CI widened by ``tol``."""
    tol = level_tolerance(paper_value) if tol is None else tol
    m, lo, hi = mean_ci(samples)
    if not math.isfinite(m):
        return Claim(name, f"{paper_value:g}", m, lo, hi, "no data", math.nan, "inconclusive")
    inside = lo - tol <= paper_value <= hi + tol
    p = float(stats.ttest_1samp(samples, paper_value).pvalue) if len(samples) > 1 and np.std(samples) > 0 else math.nan
    if not inside:
        verdict = "not reproduced"
    elif (hi - lo) / 2 > tol:
        verdict = "inconclusive"  # our interval is too wide to say anything
    else:
        verdict = "reproduced"
    return Claim(name, f"{paper_value:g}", m, lo, hi,
                 f"{what}: paper value within our 95% CI +/- {tol:g}, CI half-width <= {tol:g} "
                 "(t-test vs paper value for p)", p, verdict)


def _direction_claim(name: str, paper: str, ours: np.ndarray, p: float, test: str) -> Claim:
    m, lo, hi = mean_ci(ours)
    if not math.isfinite(p):
        verdict = "inconclusive"
    elif p < ALPHA:
        verdict = "reproduced"
    elif p > 1 - ALPHA:
        verdict = "not reproduced"
    else:
        verdict = "inconclusive"
    return Claim(name, paper, m, lo, hi, test, p, verdict)


def _ratio_claim(name: str, paper_ratio: float, num: np.ndarray, den: np.ndarray, test: str,
                 paired: bool) -> Claim:
    """A ratio claim ("x4"): the ratio of means with a bootstrap CI over trials; verdict on the CI."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    rng = np.random.default_rng(0)
    ratio = float(np.nanmean(num) / np.nanmean(den)) if np.nanmean(den) > 0 else math.inf
    boots = []
    for _ in range(2000):
        i = rng.integers(0, len(num), len(num))
        j = i if paired else rng.integers(0, len(den), len(den))
        d = np.nanmean(den[j])
        boots.append(np.nanmean(num[i]) / d if d > 0 else np.inf)
    boots = np.array(boots)
    finite = boots[np.isfinite(boots)]
    lo, hi = (np.percentile(finite, [2.5, 97.5]) if len(finite) > 10 else (math.nan, math.nan))
    p = _one_sided_paired(num, den) if paired else _one_sided_welch(num, den)
    verdict = _interval_verdict(lo, hi, paper_ratio, p)
    test += " (ratio of means, bootstrap 95% CI over trials; p: one-sided t-test that the numerator is larger)"
    if not np.nanmean(den) > 0:
        test += "; the ratio is undefined: the denominator's mean is not positive"
    return Claim(name, f"x{paper_ratio:g}", ratio, float(lo), float(hi), test, p, verdict)


def _interval_verdict(lo: float, hi: float, paper_value: float, p_direction: float) -> str:
    """Reproduced: our CI holds the paper's value and the effect's direction is significant.
    Not reproduced: our CI excludes the paper's value.  Inconclusive otherwise (too little power)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "inconclusive"
    if not lo <= paper_value <= hi:
        return "not reproduced"
    return "reproduced" if math.isfinite(p_direction) and p_direction < ALPHA else "inconclusive"


def _normalised(w: np.ndarray, cols: list[int]) -> np.ndarray:
    sub = w[:, cols]
    s = np.nansum(np.abs(sub), axis=1, keepdims=True)
    return sub / np.where(s == 0, 1, s)


def _rise_claims(exp: int, t: list[Trial], passing: tuple[float, float], scoring: tuple[float, float],
                 gain: float, tol: float | None) -> list[Claim]:
    """The paper's "pass rises from a to b, score from c to d (x gain)" claims of one experiment."""
    out = []
    for metric, label, (start, end) in (("passed", "pass", passing), ("scored", "score", scoring)):
        out.append(_level_claim(f"exp{exp}_{label}_start", start, per_trial(t, metric, "start"), tol, "first block"))
        out.append(_level_claim(f"exp{exp}_{label}_end", end, per_trial(t, metric, "end"), tol, "last 250 episodes"))
    out.append(_ratio_claim(f"exp{exp}_score_gain", gain, per_trial(t, "scored", "end"),
                            per_trial(t, "scored", "start"), f"Exp{exp} end/start scoring rate", paired=True))
    return out


def evaluate_claims(data: dict[int, list[Trial]], tol: float | None = None) -> list[Claim]:
    """Every claim of the PAPER file's "Reported results" as a row with a stated test and verdict."""
    claims: list[Claim] = []
    e = {k: v for k, v in data.items() if v}

    def have(*exps: int) -> bool:
        return all(x in e for x in exps)

    if have(1):
        t = e[1]
        claims += _rise_claims(1, t, (0.42, 0.78), (0.08, 0.32), 4.0, tol)
        # weight ratios approach each other: L1 distance of normalised U1..U4 weight vectors, start vs end
        ks, ke = final_weights(t, "kicker", "start"), final_weights(t, "kicker", "end")
        rs, re_ = final_weights(t, "receiver", "start"), final_weights(t, "receiver", "end")
        cols = [0, 1, 2, 3]
        d_start = np.nansum(np.abs(_normalised(ks, cols) - _normalised(rs, cols)), axis=1)
        d_end = np.nansum(np.abs(_normalised(ke, cols) - _normalised(re_, cols)), axis=1)
        claims.append(_direction_claim(
            "exp1_weight_ratios_converge", "kicker/receiver weight ratios approach each other", d_start - d_end,
            _one_sided_paired(d_start, d_end),
            "L1 distance of normalised w1..w4 (kicker vs receiver) falls from start to end; paired t-test"))
    if have(2):
        t = e[2]
        k5, r5 = final_weights(t, "kicker")[:, 4], final_weights(t, "receiver")[:, 4]
        claims.append(_direction_claim("exp2_kicker_w5_exceeds_receiver_w5", "kicker w5 >> receiver w5", k5 - r5,
                                       _one_sided_paired(k5, r5), "final w5 kicker - receiver; paired t-test"))
    if have(1, 2):
        a, b = per_trial(e[2], "scored", "comp"), per_trial(e[1], "scored", "comp")
        claims.append(_direction_claim("exp2_score_above_exp1", "slightly higher than Exp 1",
                                       a - np.nanmean(b), _one_sided_welch(a, b),
                                       "scoring rate over the last 500 episodes, Exp2 - Exp1; Welch t-test"))
    if have(3):
        t = e[3]
        claims += _rise_claims(3, t, (0.30, 0.70), (0.05, 0.15), 3.0, tol)
    if have(3, 4):
        p4, p3 = per_trial(e[4], "passed", "comp"), per_trial(e[3], "passed", "comp")
        m4, lo4, hi4 = mean_ci(p4)
        diff = m4 - float(np.nanmean(p3))
        pval = _one_sided_welch(p4, p3)
        se = math.sqrt(np.nanvar(p4, ddof=1) / max(1, len(p4)) + np.nanvar(p3, ddof=1) / max(1, len(p3))) \
            if len(p4) > 1 and len(p3) > 1 else math.nan
        lo, hi = (diff - 1.96 * se, diff + 1.96 * se) if math.isfinite(se) else (math.nan, math.nan)
        verdict = _interval_verdict(lo, hi, 0.06, pval)
        claims.append(Claim("exp4_pass_above_exp3", "+0.06", diff, lo, hi,
                            "pass rate over the last 500 episodes, Exp4 - Exp3 (normal 95% CI; Welch t-test)",
                            pval, verdict))
        claims.append(_ratio_claim("exp4_score_vs_exp3", 2.0, per_trial(e[4], "scored", "comp"),
                                   per_trial(e[3], "scored", "comp"), "Exp4/Exp3 scoring rate, last 500", False))
        claims.append(_ratio_claim("exp4_reward_vs_exp3", 3.0, per_trial(e[4], "reward", "comp"),
                                   per_trial(e[3], "reward", "comp"), "Exp4/Exp3 expected reward, last 500", False))
    if have(4):
        t = e[4]
        rw = final_weights(t, "receiver")  # receiver uses U2 U3 U4 U5 in Exp 4
        dominant = np.array([1.0 if np.nanargmax(np.where(np.isfinite(r[:4]), r[:4], -np.inf)) == 3 else 0.0
                             for r in rw])
        k = int(dominant.sum())
        p = float(stats.binomtest(k, len(dominant), 1 / 3, alternative="greater").pvalue)
        ci = stats.binomtest(k, len(dominant)).proportion_ci()
        claims.append(Claim("exp4_receiver_w4_dominates", "receiver's U4 weight dominates (master)",
                            k / len(dominant), ci.low, ci.high, "fraction of trials whose final receiver w4 is the "
                            "largest of its w2..w4 (Clopper-Pearson CI); binomial test vs 1/3", p,
                            "reproduced" if p < ALPHA else "not reproduced" if k / len(dominant) <= 1 / 3
                            else "inconclusive"))
        k5s, k5e = final_weights(t, "kicker", "start")[:, 4], final_weights(t, "kicker", "end")[:, 4]
        claims.append(_direction_claim("exp4_kicker_w5_grows", "kicker's interaction weight grows (servant)",
                                       k5e - k5s, _one_sided_paired(k5e, k5s), "kicker w5 end - start; paired t-test"))
        def gap(tr: Trial, which: str) -> float:
            """Mean distance (m) between the kicker's and the receiver's target cell centres."""
            w = window(tr.n, which)
            k, r = tr.kicker_cell[w], tr.receiver_cell[w]
            ok = np.isfinite(k) & np.isfinite(r)
            if not ok.any():
                return math.nan
            ck, cr = CELL_CENTRES[k[ok].astype(int)], CELL_CENTRES[r[ok].astype(int)]
            return float(np.mean(np.hypot(*(ck - cr).T)))

        g_s = np.array([gap(tr, "start") for tr in t])
        g_e = np.array([gap(tr, "end") for tr in t])
        claims.append(_direction_claim("exp4_kicker_passes_where_receiver_runs", "the kicker passes to where the "
                                       "receiver is", g_s - g_e, _one_sided_paired(g_s, g_e),
                                       "distance (m) between the kicker's and the receiver's target cells falls "
                                       "from start to end; paired t-test"))
    return claims


def write_claims(claims: list[Claim], path: Path) -> None:
    cols = ["claim", "paper", "ours", "ci_low", "ci_high", "test", "p_value", "verdict"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for c in claims:
            w.writerow(c.row())
