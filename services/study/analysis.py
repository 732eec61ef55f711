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
from fractions import Fraction
from pathlib import Path
from typing import Protocol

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


#: a relative difference this small is float rounding, not data
_ROUNDING = 1e-9


def _constant(x: np.ndarray) -> bool:
    """All values equal up to float rounding (rates and weights computed two ways differ in the last bits):
    a t-test on such samples is degenerate, and scipy warns of catastrophic cancellation."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return len(x) == 0 or float(np.ptp(x)) <= _ROUNDING * max(1.0, float(np.max(np.abs(x))))


def _greater(u: float, v: float) -> bool:
    """u > v by more than float rounding."""
    return u - v > _ROUNDING * max(1.0, abs(u), abs(v))


def mean_ci(samples: np.ndarray, level: float = 0.95, *,
            versus: np.ndarray | None = None) -> tuple[float, float, float]:
    """Mean and the two-sided t-interval of independent samples (NaN dropped); a single sample has no width.

    With ``versus``: the difference of the means ``samples - versus`` and its Welch t-interval (two
    independent groups, unequal variances); without two samples in each group it has no interval (NaN).
    """
    x = np.asarray(samples, dtype=float)
    x = x[np.isfinite(x)]
    if versus is not None:
        y = np.asarray(versus, dtype=float)
        y = y[np.isfinite(y)]
        if len(x) == 0 or len(y) == 0:
            return math.nan, math.nan, math.nan
        d = float(np.mean(x)) - float(np.mean(y))
        if len(x) < 2 or len(y) < 2:
            return d, math.nan, math.nan
        if _constant(x) and _constant(y):
            return d, d, d
        ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(level)
        return d, float(ci.low), float(ci.high)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(np.mean(x))
    if len(x) < 2 or _constant(x):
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
    """One claims.csv row: a claim's id, the paper's value or words, ours with its 95% CI, the test, p, verdict."""

    claim: str
    paper: str
    ours: float
    ci_low: float
    ci_high: float
    test: str
    p_value: float
    verdict: str

    def row(self) -> dict:
        def f(v: float) -> str:
            return "" if v is None or not math.isfinite(v) else f"{v:.4g}"

        return {"claim": self.claim, "paper": self.paper, "ours": f(self.ours), "ci_low": f(self.ci_low),
                "ci_high": f(self.ci_high), "test": self.test, "p_value": f(self.p_value), "verdict": self.verdict}


# ---- what a claim measures: per-trial samples of one experiment ----------------------------------
Studies = dict[int, list[Trial]]   # {experiment: trials}, as load_episodes returns


class Measure(Protocol):
    """Per-trial samples of experiment ``exp`` (one value per trial)."""

    exp: int

    def __call__(self, e: Studies) -> np.ndarray: ...


@dataclass(frozen=True)
class Rate:
    """Per-trial mean of ``metric`` ("passed", "scored", "reward") over the ``which`` window."""

    exp: int
    metric: str
    which: str

    def __call__(self, e: Studies) -> np.ndarray:
        return per_trial(e[self.exp], self.metric, self.which)


@dataclass(frozen=True)
class FinalWeight:
    """Per-trial mean weight ``w{index + 1}`` of ``role`` over the ``which`` window."""

    exp: int
    role: str
    index: int
    which: str = "end"

    def __call__(self, e: Studies) -> np.ndarray:
        return final_weights(e[self.exp], self.role, self.which)[:, self.index]


def _normalised(w: np.ndarray, cols: list[int]) -> np.ndarray:
    sub = w[:, cols]
    s = np.nansum(np.abs(sub), axis=1, keepdims=True)
    return sub / np.where(s == 0, 1, s)


@dataclass(frozen=True)
class WeightRatioDistance:
    """Per trial: L1 distance between the kicker's and the receiver's normalised w1..w4 over ``which``."""

    exp: int
    which: str

    def __call__(self, e: Studies) -> np.ndarray:
        cols = [0, 1, 2, 3]
        k, r = final_weights(e[self.exp], "kicker", self.which), final_weights(e[self.exp], "receiver", self.which)
        return np.nansum(np.abs(_normalised(k, cols) - _normalised(r, cols)), axis=1)


@dataclass(frozen=True)
class TargetGap:
    """Per trial: mean distance (m) between the kicker's and the receiver's target cell centres."""

    exp: int
    which: str

    def __call__(self, e: Studies) -> np.ndarray:
        return np.array([self._gap(tr) for tr in e[self.exp]])

    def _gap(self, tr: Trial) -> float:
        w = window(tr.n, self.which)
        k, r = tr.kicker_cell[w], tr.receiver_cell[w]
        ok = np.isfinite(k) & np.isfinite(r)
        if not ok.any():
            return math.nan
        ck, cr = CELL_CENTRES[k[ok].astype(int)], CELL_CENTRES[r[ok].astype(int)]
        return float(np.mean(np.hypot(*(ck - cr).T)))


@dataclass(frozen=True)
class ReceiverW4Largest:
    """Per trial: 1 when the receiver's final w4 is the largest of its (used) w1..w4, else 0."""

    exp: int

    def __call__(self, e: Studies) -> np.ndarray:
        rw = final_weights(e[self.exp], "receiver")  # the receiver uses U2 U3 U4 U5 in Exp 4
        return np.array([1.0 if np.nanargmax(np.where(np.isfinite(r[:4]), r[:4], -np.inf)) == 3 else 0.0
                         for r in rw])


# ---- the paper's claims -------------------------------------------------------------------------
CLAIM_TESTS = ("level", "ratio", "difference", "direction", "share")


@dataclass(frozen=True)
class PaperClaim:
    """One claim of the PAPER file's "Reported results" and the test our data put it to.

    test : "level" -- the paper's rate ``value`` lies within our CI of ``measure`` widened by the
           tolerance (:func:`level_tolerance`, or evaluate_claims' ``tol``);
           "ratio" -- our ratio of means ``measure / versus`` (bootstrap CI) holds the paper's factor
           ``value`` and the numerator is significantly larger;
           "difference" -- our difference of means ``measure - versus`` (Welch t-interval) holds the
           paper's ``value`` and is significantly positive;
           "direction" -- ``measure`` is significantly larger than ``versus`` (one-sided t-test);
           "share" -- the share of trials with ``measure`` = 1 is significantly above chance ``value``.
    paired : ``measure`` and ``versus`` are the same trials (paired t-test) or two experiments (Welch).
    method : what is compared, the start of claims.csv's ``test`` column.
    """

    id: str
    text: str
    test: str
    measure: Measure
    versus: Measure | None = None
    value: float | None = None
    paired: bool = True
    method: str = ""

    def __post_init__(self) -> None:
        if self.test not in CLAIM_TESTS:
            raise ValueError(f"claim {self.id}: unknown test {self.test!r}; expected one of {', '.join(CLAIM_TESTS)}")
        if (self.versus is None) != (self.test in ("level", "share")):
            raise ValueError(f"claim {self.id}: a {self.test} test {'takes no' if self.versus else 'needs a'} versus")
        if self.value is None and self.test not in ("direction",):
            raise ValueError(f"claim {self.id}: a {self.test} test needs the paper's value")

    @property
    def experiments(self) -> tuple[int, ...]:
        """The experiments the claim needs (it is skipped unless all of them were run)."""
        return tuple(sorted({m.exp for m in (self.measure, self.versus) if m is not None}))

    @property
    def paper(self) -> str:
        """The claims.csv ``paper`` column: the paper's number, or its words when it gives none."""
        if self.test == "level":
            return f"{self.value:g}"
        if self.test == "ratio":
            return f"x{self.value:g}"
        if self.test == "difference":
            return f"{self.value:+g}"
        return self.text


def _rise(exp: int, passing: tuple[float, float], scoring: tuple[float, float], gain: float) -> tuple:
    """The paper's "pass rises from a to b, score from c to d (x gain)" claims of one experiment."""
    out = []
    for metric, label, name, (start, end) in (("passed", "pass", "pass", passing),
                                              ("scored", "score", "scoring", scoring)):
        out.append(PaperClaim(f"exp{exp}_{label}_start", f"Exp {exp}: the {name} rate starts near {start:.0%}",
                              "level", Rate(exp, metric, "start"), value=start, method="first block"))
        out.append(PaperClaim(f"exp{exp}_{label}_end", f"Exp {exp}: the {name} rate ends near {end:.0%}",
                              "level", Rate(exp, metric, "end"), value=end, method="last 250 episodes"))
    out.append(PaperClaim(f"exp{exp}_score_gain", f"Exp {exp}: the scoring rate grows x{gain:g}", "ratio",
                          Rate(exp, "scored", "end"), Rate(exp, "scored", "start"), value=gain,
                          method=f"Exp{exp} end/start scoring rate"))
    return tuple(out)


#: every claim, in claims.csv's order
CLAIMS: tuple[PaperClaim, ...] = (
    *_rise(1, passing=(0.42, 0.78), scoring=(0.08, 0.32), gain=4.0),
    PaperClaim("exp1_weight_ratios_converge", "kicker/receiver weight ratios approach each other", "direction",
               WeightRatioDistance(1, "start"), WeightRatioDistance(1, "end"),
               method="L1 distance of normalised w1..w4 (kicker vs receiver) falls from start to end"),
    PaperClaim("exp2_kicker_w5_exceeds_receiver_w5", "kicker w5 >> receiver w5", "direction",
               FinalWeight(2, "kicker", 4), FinalWeight(2, "receiver", 4), method="final w5 kicker - receiver"),
    PaperClaim("exp2_score_above_exp1", "slightly higher than Exp 1", "direction",
               Rate(2, "scored", "comp"), Rate(1, "scored", "comp"), paired=False,
               method="scoring rate over the last 500 episodes, Exp2 - Exp1"),
    *_rise(3, passing=(0.30, 0.70), scoring=(0.05, 0.15), gain=3.0),
    PaperClaim("exp4_pass_above_exp3", "Exp 4 passes 6 points more often than Exp 3", "difference",
               Rate(4, "passed", "comp"), Rate(3, "passed", "comp"), value=0.06, paired=False,
               method="pass rate over the last 500 episodes, Exp4 - Exp3"),
    PaperClaim("exp4_score_vs_exp3", "Exp 4 scores twice as often as Exp 3", "ratio",
               Rate(4, "scored", "comp"), Rate(3, "scored", "comp"), value=2.0, paired=False,
               method="Exp4/Exp3 scoring rate, last 500"),
    PaperClaim("exp4_reward_vs_exp3", "Exp 4 earns three times Exp 3's expected reward", "ratio",
               Rate(4, "reward", "comp"), Rate(3, "reward", "comp"), value=3.0, paired=False,
               method="Exp4/Exp3 expected reward, last 500"),
    PaperClaim("exp4_receiver_w4_dominates", "receiver's U4 weight dominates (master)", "share",
               ReceiverW4Largest(4), value=1 / 3,
               method="fraction of trials whose final receiver w4 is the largest of its w2..w4"),
    PaperClaim("exp4_kicker_w5_grows", "kicker's interaction weight grows (servant)", "direction",
               FinalWeight(4, "kicker", 4, "end"), FinalWeight(4, "kicker", 4, "start"),
               method="kicker w5 end - start"),
    PaperClaim("exp4_kicker_passes_where_receiver_runs", "the kicker passes to where the receiver is", "direction",
               TargetGap(4, "start"), TargetGap(4, "end"),
               method="distance (m) between the kicker's and the receiver's target cells falls from start to end"),
)


# ---- the tests ----------------------------------------------------------------------------------
def _one_sided_paired(a: np.ndarray, b: np.ndarray) -> float:
    """p-value of H1: mean(a - b) > 0 (paired t-test; sign-free cases handled)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d = d[np.isfinite(d)]
    if len(d) < 2:
        return math.nan
    if _constant(d):
        return 0.0 if _greater(float(d.mean()), 0.0) else 1.0
    return float(stats.ttest_1samp(d, 0.0, alternative="greater").pvalue)


def _one_sided_welch(a: np.ndarray, b: np.ndarray) -> float:
    """p-value of H1: mean(a) > mean(b) (Welch's t-test across trials)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if _constant(a) and _constant(b):
        return 0.0 if _greater(float(a.mean()), float(b.mean())) else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def _one_sided(c: PaperClaim, a: np.ndarray, b: np.ndarray) -> float:
    return _one_sided_paired(a, b) if c.paired else _one_sided_welch(a, b)


def level_tolerance(paper_value: float) -> float:
    """How far outside our CI a paper's rate may lie and still count as reproduced: a quarter of the
    paper's value, at least 3 and at most 10 percentage points (8% -> 3 points, 42% -> 10 points)."""
    return min(0.10, max(0.03, 0.25 * abs(paper_value)))


def _level(c: PaperClaim, samples: np.ndarray, _versus: None, tol: float | None) -> Claim:
    """Reproduced when the paper's value is within our CI widened by the tolerance and the CI is no
    wider than it (inconclusive when wider)."""
    tol = level_tolerance(c.value) if tol is None else tol
    m, lo, hi = mean_ci(samples)
    if not math.isfinite(m):
        return Claim(c.id, c.paper, m, lo, hi, "no data", math.nan, "inconclusive")
    inside = lo - tol <= c.value <= hi + tol
    p = float(stats.ttest_1samp(samples, c.value).pvalue) if len(samples) > 1 and not _constant(samples) else math.nan
    if not inside:
        verdict = "not reproduced"
    elif (hi - lo) / 2 > tol:
        verdict = "inconclusive"  # our interval is too wide to say anything
    else:
        verdict = "reproduced"
    return Claim(c.id, c.paper, m, lo, hi,
                 f"{c.method}: paper value within our 95% CI +/- {tol:g}, CI half-width <= {tol:g} "
                 "(t-test vs paper value for p)", p, verdict)


def _direction(c: PaperClaim, a: np.ndarray, b: np.ndarray, _tol: float | None) -> Claim:
    """Reproduced when the one-sided test gives p < ALPHA, not reproduced when p > 1 - ALPHA; the
    reported effect is a - b (paired) or a - mean(b) (two experiments)."""
    m, lo, hi = mean_ci(a - b if c.paired else a - np.nanmean(b))
    p = _one_sided(c, a, b)
    if not math.isfinite(p):
        verdict = "inconclusive"
    elif p < ALPHA:
        verdict = "reproduced"
    elif p > 1 - ALPHA:
        verdict = "not reproduced"
    else:
        verdict = "inconclusive"
    return Claim(c.id, c.paper, m, lo, hi, f"{c.method}; {'paired' if c.paired else 'Welch'} t-test", p, verdict)


def _ratio(c: PaperClaim, num: np.ndarray, den: np.ndarray, _tol: float | None) -> Claim:
    """The ratio of means with a bootstrap CI over trials; the verdict on the CI (:func:`_interval_verdict`)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    rng = np.random.default_rng(0)
    ratio = float(np.nanmean(num) / np.nanmean(den)) if np.nanmean(den) > 0 else math.inf
    boots = []
    for _ in range(2000):
        i = rng.integers(0, len(num), len(num))
        j = i if c.paired else rng.integers(0, len(den), len(den))
        d = np.nanmean(den[j])
        boots.append(np.nanmean(num[i]) / d if d > 0 else np.inf)
    boots = np.array(boots)
    finite = boots[np.isfinite(boots)]
    # a percentile interval needs (almost) every resample defined: the finite ones alone are the resamples
    # whose denominator happened to be positive, a biased subset when the mean is near 0
    defined = len(finite) >= 0.975 * len(boots) and np.nanmean(den) > 0
    lo, hi = np.percentile(finite, [2.5, 97.5]) if defined else (math.nan, math.nan)
    p = _one_sided(c, num, den)
    test = c.method + " (ratio of means, bootstrap 95% CI over trials; p: one-sided t-test that the numerator is larger)"
    if not np.nanmean(den) > 0:
        test += "; the ratio is undefined: the denominator's mean is not positive"
    elif not defined:
        test += (f"; no interval: the denominator's mean is not positive in {len(boots) - len(finite)} of "
                 f"{len(boots)} resamples")
    return Claim(c.id, c.paper, ratio, float(lo), float(hi), test, p, _interval_verdict(lo, hi, c.value, p))


def _difference(c: PaperClaim, a: np.ndarray, b: np.ndarray, _tol: float | None) -> Claim:
    """The difference of means with its Welch t-interval; the verdict on the CI (:func:`_interval_verdict`)."""
    diff, lo, hi = mean_ci(a, versus=b)
    p = _one_sided(c, a, b)
    return Claim(c.id, c.paper, diff, lo, hi, f"{c.method} (Welch 95% CI; Welch t-test)", p,
                 _interval_verdict(lo, hi, c.value, p))


def _share(c: PaperClaim, hits: np.ndarray, _versus: None, _tol: float | None) -> Claim:
    """The share of trials with a hit, its Clopper-Pearson CI, and a binomial test against chance."""
    k, n = int(hits.sum()), len(hits)
    p = float(stats.binomtest(k, n, c.value, alternative="greater").pvalue)
    ci = stats.binomtest(k, n).proportion_ci()
    verdict = "reproduced" if p < ALPHA else "not reproduced" if k / n <= c.value else "inconclusive"
    return Claim(c.id, c.paper, k / n, ci.low, ci.high,
                 f"{c.method} (Clopper-Pearson CI); binomial test vs {Fraction(c.value).limit_denominator(100)}",
                 p, verdict)


def _interval_verdict(lo: float, hi: float, paper_value: float, p_direction: float) -> str:
    """Reproduced: our CI holds the paper's value and the effect's direction is significant.
    Not reproduced: our CI excludes the paper's value.  Inconclusive otherwise (too little power)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "inconclusive"
    if not lo <= paper_value <= hi:
        return "not reproduced"
    return "reproduced" if math.isfinite(p_direction) and p_direction < ALPHA else "inconclusive"


#: each test: (claim, measure's samples, versus' samples or None, the level tolerance override) -> Claim
_TESTS = {"level": _level, "ratio": _ratio, "difference": _difference, "direction": _direction, "share": _share}


def evaluate_claims(data: Studies, tol: float | None = None) -> list[Claim]:
    """Every claim of :data:`CLAIMS` whose experiments were run, as a row with its test and verdict.

    ``tol`` replaces :func:`level_tolerance` for the level claims."""
    e = {k: v for k, v in data.items() if v}
    return [_TESTS[c.test](c, c.measure(e), None if c.versus is None else c.versus(e), tol)
            for c in CLAIMS if all(x in e for x in c.experiments)]


def write_claims(claims: list[Claim], path: Path) -> None:
    cols = ["claim", "paper", "ours", "ci_low", "ci_high", "test", "p_value", "verdict"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for c in claims:
            w.writerow(c.row())
