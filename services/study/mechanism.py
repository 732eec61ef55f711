"""Why the rates are what they are, from a study's log: the REPORT's "Mechanism" tables.

* **Per experiment, at the start and at the end** (the first and the last ``window`` episodes of every
  trial, pooled; ``window`` = 250, or a quarter of a shorter run): passes received, goals, the
  conversion P(goal | pass received) and the learners' policy concentration (the mean of the
  per-episode columns ``kicker_max_pi``, ``kicker_entropy``, ``receiver_max_pi``,
  ``receiver_entropy``; entropy in nats, 3.56 for a uniform policy over the 35 cells).  The paper's
  numbers imply a conversion of 19% -> 41% in Exp 1 (8/42 and 32/78) and 17% -> 21% in Exp 3.
* **By distance band** of the kicker's target cell to the goal centre (52.5, 0), over every received
  pass (a direct shot that scores counts as a received pass, as the judge counts it): how many, and
  the shares of goals and of shots saved.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from services.learning.cells import CELL_CENTRES, GOAL_MOUTH_CENTRE, N_CELLS

WINDOW = 250
#: upper edges of the distance bands, metres from the goal centre (the last band is open)
BANDS = (12.5, 17.5)
#: the conversion P(goal | pass received) the paper's rates imply, per experiment: (start, end)
PAPER_CONVERSION = {1: (8 / 42, 32 / 78), 3: (5 / 30, 15 / 70)}
POLICY_COLUMNS = ("kicker_max_pi", "kicker_entropy", "receiver_max_pi", "receiver_entropy")


@dataclass(frozen=True)
class WindowRow:
    experiment: int
    window: str            # "start" or "end"
    episodes: int
    passes: float
    goals: float
    policy: tuple[float, ...]   # the means of POLICY_COLUMNS (nan where the log has none)

    @property
    def conversion(self) -> float:
        return self.goals / self.passes if self.passes > 0 else math.nan


@dataclass(frozen=True)
class BandRow:
    band: str
    received: int
    goals: float
    saved: float


def _float(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.nan


def _mean(xs: list[float]) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return math.fsum(xs) / len(xs) if xs else math.nan


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def window_table(rows: list[dict[str, str]]) -> list[WindowRow]:
    trials: dict[tuple[int, int], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        trials[(int(r["experiment"]), int(r["trial"]))].append(r)
    pooled: dict[tuple[int, str], list[dict[str, str]]] = defaultdict(list)
    for (exp, _), rs in trials.items():
        rs.sort(key=lambda r: int(r["episode"]))
        w = max(1, min(WINDOW, len(rs) // 4))
        pooled[(exp, "start")] += rs[:w]
        pooled[(exp, "end")] += rs[-w:]
    out = []
    for exp in sorted({e for e, _ in pooled}):
        for name in ("start", "end"):
            rs = pooled[(exp, name)]
            n = len(rs)
            out.append(WindowRow(exp, name, n, sum(r["pass"] == "1" for r in rs) / n,
                                 sum(r["outcome"] == "GOAL" for r in rs) / n,
                                 tuple(_mean([_float(r.get(c, "")) for r in rs]) for c in POLICY_COLUMNS)))
    return out


def _band_name(i: int) -> str:
    if i == 0:
        return f"<= {BANDS[0]:g} m"
    if i == len(BANDS):
        return f"> {BANDS[-1]:g} m"
    return f"{BANDS[i - 1]:g}-{BANDS[i]:g} m"


def distance_bands(rows: list[dict[str, str]]) -> list[BandRow]:
    gx, gy = GOAL_MOUTH_CENTRE
    counts = [[0, 0, 0] for _ in range(len(BANDS) + 1)]   # received, goals, saved
    for r in rows:
        cell = r["kicker_cell"]
        if r["pass"] != "1" or not cell.isdigit() or int(cell) >= N_CELLS:
            continue
        x, y = CELL_CENTRES[int(cell)]
        d = math.hypot(float(x) - gx, float(y) - gy)
        i = next((k for k, edge in enumerate(BANDS) if d <= edge), len(BANDS))
        c = counts[i]
        c[0] += 1
        c[1] += r["outcome"] == "GOAL"
        c[2] += r["outcome"] == "SHOT_SAVED"
    return [BandRow(_band_name(i), n, g / n if n else math.nan, s / n if n else math.nan)
            for i, (n, g, s) in enumerate(counts)]


def _p(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{100 * v:.1f}%"


def _f(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.2f}"


def markdown(rows: list[dict[str, str]]) -> list[str]:
    """The REPORT's "Mechanism" section, as lines."""
    table = window_table(rows)
    lines = ["## Mechanism (from the log)", "",
             f"Per experiment, the first and the last {WINDOW} episodes of every trial pooled (a quarter of a shorter "
             "run). Conversion = P(goal | pass received); the paper's rates imply "
             + " and ".join(f"{_p(a)} -> {_p(b)} in Exp {e}" for e, (a, b) in sorted(PAPER_CONVERSION.items()))
             + ". Policy: the mean of the per-episode "
             "largest probability and entropy (nats; 3.56 is uniform over 35 cells).", "",
             "| exp | window | passes | goals | conversion | paper's conversion | kicker max pi | kicker entropy "
             "| receiver max pi | receiver entropy |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in table:
        paper = PAPER_CONVERSION.get(r.experiment)
        pc = "-" if paper is None else _p(paper[0 if r.window == "start" else 1])
        lines.append(f"| {r.experiment} | {r.window} | {_p(r.passes)} | {_p(r.goals)} | {_p(r.conversion)} | {pc} | "
                     + " | ".join(_f(v) for v in r.policy) + " |")
    lines += ["", "Received passes by the distance of the kicker's target cell to the goal centre (every experiment; "
              "a direct shot that scores counts as received):", "",
              "| distance | received | goals | saved |", "| --- | --- | --- | --- |"]
    for b in distance_bands(rows):
        lines.append(f"| {b.band} | {b.received:,} | {_p(b.goals)} | {_p(b.saved)} |")
    return lines
