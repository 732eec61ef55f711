"""``freekick calibrate``: the opponents' calibration.

Untrained play (the learners' weights frozen at their random initial values) of Exp 1 and 3, each
setting a small :mod:`services.study.reproduce` study: with ``--opponents planner`` over a grid of
defender x goalie strengths (``OUT/defender_D_goalie_G``); with the trilearn opponents (the
default) at one setting of their knobs, given as ``--defender-arg`` / ``--goalie-arg`` flags
(``OUT/trilearn``; a sweep is one call per setting).  ``OUT/calibration.csv`` and
``OUT/calibration.md`` compare the pass and score rates with the paper's starting rates and name
the closest setting.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from common.runtime import ArgumentParser, run_cli, setup_logging
from services.run_config import (
    StudyConfig,
    add_run_arguments,
    check_strength,
    flag_type,
    run_config_from_args,
)
from services.study.reproduce import DEFAULT_SEED, run_study

#: the paper's starting (pass, score) rates of Exp 1 and 3
CAL_TARGETS = {1: (0.42, 0.08), 3: (0.30, 0.05)}


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog="freekick calibrate",
                        description="Untrained play (weights frozen at their random initial values) over a grid of "
                                    "opponent strengths; the table shows pass and score rates against the paper's "
                                    "starting rates.")
    ap.add_argument("--out", type=Path, required=True)
    for role in ("defender", "goalie"):
        flag = f"--{role}-strengths"
        ap.add_argument(flag, type=flag_type(flag, float, check_strength), nargs="+", default=[0.5, 0.75, 1.0],
                        help=f"{role} strengths in [0, 1] to try (default 0.5 0.75 1)")
    add_run_arguments(ap, "episodes", "seed", "opponents", "defender_args", "goalie_args", episodes=200,
                      seed=DEFAULT_SEED)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    return ap


def calibration_studies(ns) -> list[StudyConfig]:
    """One study of Exp 1 and 3 with frozen learners per setting: each (defender, goalie) strength
    pair of the planner opponents, or the one knob setting of the trilearn opponents."""
    if ns.opponents == "trilearn":   # the strengths are the planner's knob
        return [StudyConfig(out=ns.out / "trilearn", experiments=(1, 3), trials=ns.trials, jobs=ns.jobs,
                            run=run_config_from_args(ns, frozen=True))]
    return [StudyConfig(out=ns.out / f"defender_{ds:g}_goalie_{gs:g}", experiments=(1, 3), trials=ns.trials,
                        jobs=ns.jobs, run=run_config_from_args(ns, defender_strength=ds, goalie_strength=gs,
                                                               frozen=True))
            for ds in ns.defender_strengths for gs in ns.goalie_strengths]


def _setting(cfg: StudyConfig) -> tuple[str, str]:
    """The (defender, goalie) labels of a calibration study's setting."""
    run = cfg.run
    if run.opponents == "trilearn":
        return " ".join(run.defender_args) or "default", " ".join(run.goalie_args) or "default"
    return f"{run.defender_strength:g}", f"{run.goalie_strength:g}"


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = _parser().parse_args(argv)
        studies = calibration_studies(ns)   # every parameter checked before the first run
        setup_logging("calibrate")
        rows = []
        for cfg in studies:
            rc = run_study(cfg, figures=False)
            if rc not in (0, 1):
                return rc
            rows.extend(_calibration_rows(cfg))
        _write_calibration(rows, ns.out)
        return 0

    return run_cli("freekick calibrate", run)


def _calibration_rows(cfg: StudyConfig) -> list[dict]:
    from services.study.analysis import load_episodes

    defender, goalie = _setting(cfg)
    path = cfg.out / "episodes.csv"
    if not path.exists():
        return []
    data = load_episodes(path)
    rows = []
    for exp, trials in sorted(data.items()):
        passed = sum(float(t.passed.sum()) for t in trials) / max(1, sum(t.n for t in trials))
        scored = sum(float(t.scored.sum()) for t in trials) / max(1, sum(t.n for t in trials))
        tp, ts = CAL_TARGETS[exp]
        rows.append({"defender": defender, "goalie": goalie, "experiment": exp, "episodes": sum(t.n for t in trials),
                     "pass_rate": round(passed, 3), "score_rate": round(scored, 3), "paper_pass": tp,
                     "paper_score": ts, "distance": round(abs(passed - tp) + abs(scored - ts), 3)})
    return rows


def _write_calibration(rows: list[dict], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    if not rows:
        return
    with open(out / "calibration.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    by_s: dict[tuple[str, str], float] = {}
    for r in rows:
        key = (r["defender"], r["goalie"])
        by_s[key] = by_s.get(key, 0.0) + r["distance"]
    best = min(by_s, key=by_s.get)
    lines = ["| defender | goalie | exp | episodes | pass | paper pass | score | paper score |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['defender']} | {r['goalie']} | {r['experiment']} | {r['episodes']} | {r['pass_rate']:.3f} "
              f"| {r['paper_pass']} | {r['score_rate']:.3f} | {r['paper_score']} |" for r in rows]
    lines += ["", "Untrained play: weights frozen at their random initial values (U[10, 30]). Closest to the paper's "
              "starting rates (sum of absolute gaps in pass and score rate over Exp 1 and 3): "
              f"defender {best[0]}, goalie {best[1]}"]
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
