"""The study's outputs: fig2..fig6.png, cells.png, claims.csv and REPORT.md from the merged episodes.csv."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from services.study.analysis import evaluate_claims, load_episodes, mean_ci, per_trial, write_claims
from services.study.figures import cells_figure, draw_all
from services.study.mechanism import markdown as mechanism_markdown
from services.study.mechanism import read_rows

PAPER_NUMBERS = {1: ("42% -> 78%", "8% -> 32%"), 2: ("-", "slightly above Exp 1"), 3: ("30% -> 70%", "5% -> 15%"),
                 4: ("Exp 3 + 6 points", "about 2 x Exp 3")}


def _pct(m: float, lo: float, hi: float) -> str:
    if not math.isfinite(m):
        return "-"
    return f"{100 * m:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _opponents(run) -> str:
    """The opponent model and its knobs, in words."""
    if run.opponents == "planner":
        return f"planner, strength defender {run.defender_strength:g}, goalie {run.goalie_strength:g}"
    knobs = " ".join((*run.defender_args, *run.goalie_args))
    return f"trilearn ({knobs or 'default knobs'})"


def write_outputs(cfg, wall_s: float | None) -> Path:
    """Draw the figures, test the claims and write REPORT.md in ``cfg.out``; returns the report path
    (``wall_s`` None: a report redrawn with ``--report-only``, no run in this invocation)."""
    out: Path = cfg.out
    data = load_episodes(out / "episodes.csv")
    draw_all(data, out)
    cells_figure(data, out / "cells.png")
    claims = evaluate_claims(data)
    write_claims(claims, out / "claims.csv")

    lines = [
        "# Reproduction report: free-kick learning (IJAE 2(1), 2011)",
        "",
        f"Study: experiments {', '.join(map(str, sorted(data)))}; {cfg.trials} trials x {cfg.run.episodes} episodes "
        f"each; opponents {_opponents(cfg.run)}; "
        f"perception {'fullstate' if cfg.run.fullstate else 'noisy sense (default)'}; base seed {cfg.run.seed}.",
        (f"Wall time of this invocation: {wall_s:.0f} s with {cfg.jobs} runs at once ({_timing_note(out)})."
         if wall_s is not None else f"Report redrawn from the log (`--report-only`); the runs: {_timing_note(out)}."),
        "",
        "Every number is a mean over trials with a 95% t-interval across trials (trials are the independent units). "
        "Start = episodes 1-50; end = the last 250 episodes; comparisons between experiments use the last 500 "
        "(windows shrink to a quarter of the run for short runs).",
        "",
        "## Rates per experiment",
        "",
        "| exp | paper pass | pass start | pass end | paper score | score start | score end | reward end |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for exp, trials in sorted(data.items()):
        ps, pe = mean_ci(per_trial(trials, "passed", "start")), mean_ci(per_trial(trials, "passed", "end"))
        ss, se = mean_ci(per_trial(trials, "scored", "start")), mean_ci(per_trial(trials, "scored", "end"))
        re_ = mean_ci(per_trial(trials, "reward", "end"))
        pp, psc = PAPER_NUMBERS.get(exp, ("-", "-"))
        lines.append(f"| {exp} | {pp} | {_pct(*ps)} | {_pct(*pe)} | {psc} | {_pct(*ss)} | {_pct(*se)} | "
                     f"{re_[0]:.1f} [{re_[1]:.1f}, {re_[2]:.1f}] |")
    lines += ["", "## Claims", "",
              "Verdict rules: a level claim is *reproduced* when the paper's value lies within our 95% CI widened by "
              "a tolerance (a quarter of the paper's value, 3 to 10 points) and our CI is no wider than that "
              "tolerance on each side (*inconclusive* when it is wider); a difference or ratio claim when our CI holds the paper's value and the one-sided test of "
              "its direction gives p < 0.05 (*inconclusive* when the CI holds it but the test does not, *not "
              "reproduced* when the CI excludes it); a direction claim when its one-sided test gives p < 0.05, *not "
              "reproduced* when p > 0.95. The same rows are in `claims.csv`.", "",
              "| claim | paper | ours | 95% CI | test | p | verdict |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in claims:
        r = c.row()
        lines.append(f"| {r['claim']} | {r['paper']} | {r['ours']} | [{r['ci_low']}, {r['ci_high']}] | {r['test']} | "
                     f"{r['p_value']} | **{r['verdict']}** |")
    counts = {v: sum(1 for c in claims if c.verdict == v) for v in ("reproduced", "not reproduced", "inconclusive")}
    lines += ["", f"Summary: {counts['reproduced']} reproduced, {counts['not reproduced']} not reproduced, "
              f"{counts['inconclusive']} inconclusive of {len(claims)} claims.", ""]
    lines += mechanism_markdown(read_rows(out / "episodes.csv"))
    lines += ["", "## Figures", "",
              "- `fig2.png` passing success rate, `fig3.png` scoring rate, `fig4.png` expected reward (blocks of 50, "
              "ensemble mean, 95% band)",
              "- `fig5.png` one trial's weight trajectories per agent and experiment",
              "- `fig6.png` Exp 4 master-servant relation: where the receiver runs, where the kicker passes, agreement",
              "- `cells.png` where the kicker and the receiver aim, first and last 200 episodes, per experiment",
              "", "![fig2](fig2.png)", "![fig3](fig3.png)", "![fig4](fig4.png)", "![fig5](fig5.png)", "![fig6](fig6.png)",
              "![cells](cells.png)",
              "", "## Final weights (mean over trials, end window)", ""]
    lines += _weights_table(data)
    calib = out.parent / "calibration.md"
    if calib.exists():
        lines += ["", "## Opponent calibration", "", calib.read_text()]
    path = out / "REPORT.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _weights_table(data) -> list[str]:
    from services.study.analysis import final_weights

    rows = ["| exp | agent | w1 | w2 | w3 | w4 | w5 |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for exp, trials in sorted(data.items()):
        for role in ("kicker", "receiver"):
            w = final_weights(trials, role)
            m = np.array([np.nanmean(col) if np.isfinite(col).any() else np.nan for col in w.T])
            rows.append(f"| {exp} | {role} | " + " | ".join("-" if not math.isfinite(v) else f"{v:.1f}" for v in m)
                        + " |")
    return rows


def _timing_note(out: Path) -> str:
    try:
        sessions = json.loads((out / "timing.json").read_text())["sessions"]
    except (FileNotFoundError, KeyError, json.JSONDecodeError):
        return "no timing file"
    total = sum(s["wall_s"] for s in sessions)
    return f"{len(sessions)} invocation(s), {total:.0f} s in all"
