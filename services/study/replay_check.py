"""``freekick replay-check DIR``: does a finished study replay from its seeds?

A study's trials are reproducible (the server holds its start until every participant has joined,
every generator is seeded from the run's seed: tests/study/test_reproducible.py), so a committed
study needs no second copy to be trusted: rerun some of its trials and compare.  This command
reads the study's parameters from ``DIR/study.json``, reruns the chosen trials, each as the
``freekick train`` run the study started for it (same flags, same run id, so the ``run`` column
replays too), and compares every row with that trial's rows in ``DIR/episodes.csv`` (or the
committed ``DIR/episodes.csv.gz``), field by field.

It prints one line per trial (identical, or the first row and column that differ) and exits 0 when
every checked trial replays, 1 when one does not; when one does not, also whether this machine's
Python, numpy, msgpack, zenoh and C library are those the study recorded (services/study/provenance.py).
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

from common.runtime import ArgumentParser, UsageError, die_with_parent, run_cli, setup_logging
from services.run_config import RunConfig, StudyConfig
from services.study.provenance import compare_line, platform_record


@dataclass
class Check:
    """One trial's verdict."""

    name: str
    rows: int
    difference: str | None = None   # None: identical
    seconds: float = 0.0

    def line(self) -> str:
        if self.difference is None:
            return f"{self.name}: identical ({self.rows} rows, {self.seconds:.0f} s)"
        return f"{self.name}: DIFFERS: {self.difference}"


def study_rows(out: Path) -> tuple[list[str], dict[str, list[list[str]]]]:
    """The study's merged log: its header and each trial's rows (by trial name, in episode order)."""
    plain, packed = out / "episodes.csv", out / "episodes.csv.gz"
    if plain.is_file():
        text = plain.read_text()
    elif packed.is_file():
        with gzip.open(packed, "rt") as fh:
            text = fh.read()
    else:
        raise UsageError(f"{out} has no episodes.csv or episodes.csv.gz: nothing to check against")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if not header or "experiment" not in header or "trial" not in header:
        raise UsageError(f"{out}: the episode log has no experiment/trial header")
    e, t = header.index("experiment"), header.index("trial")
    trials: dict[str, list[list[str]]] = {}
    for row in reader:
        if len(row) == len(header):
            trials.setdefault(RunConfig(experiment=int(row[e]), trial=int(row[t])).name, []).append(row)
    return header, trials


def compare(name: str, header: list[str], want: list[list[str]], got_path: Path) -> Check:
    """Compare a rerun trial's episodes.csv with its rows in the study's log, field by field."""
    try:
        with open(got_path, newline="") as fh:
            reader = csv.reader(fh)
            got_header = next(reader, [])
            got = list(reader)
    except FileNotFoundError:
        return Check(name, 0, "the rerun wrote no episodes.csv")
    if got_header != header:
        return Check(name, len(got), f"other columns ({len(got_header)} against the study's {len(header)})")
    for i, (a, b) in enumerate(zip(want, got, strict=False)):
        if a != b:
            if len(b) != len(a):
                return Check(name, len(got), f"row {i + 1} of the rerun has {len(b)} fields, not {len(a)}")
            col = next(j for j in range(len(header)) if a[j] != b[j])
            return Check(name, len(got), f"row {i + 1} (episode {a[header.index('episode')]}), column "
                                         f"{header[col]!r}: study {a[col]!r}, rerun {b[col]!r}")
    if len(want) != len(got):
        return Check(name, len(got), f"{len(got)} rows rerun, {len(want)} in the study")
    return Check(name, len(got))


def _train_command(study: StudyConfig, trial: RunConfig, runs_dir: Path) -> list[str]:
    """The trial's run as the study started it (its flags and run id, on mutual TLS when the study
    was), alone on an embedded bus."""
    from services.study.reproduce import Study, train_command

    return train_command((trial,), runs_dir, Study(study).run_id, tls=study.tls)


def check_trials(study: StudyConfig, names: list[str], jobs: int, timeout_s: float,
                 episodes: int | None = None) -> list[Check]:
    """Rerun the named trials (only their first ``episodes`` episodes when given) and compare."""
    header, rows = study_rows(study.out)
    if episodes is not None:
        rows = {name: trial_rows[:episodes] for name, trial_rows in rows.items()}
    by_name = {t.name: t for t in study.trial_runs()}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise UsageError(f"no trial {unknown[0]!r} in the study (one of {', '.join(sorted(by_name)[:4])}, ...)")
    missing = [n for n in names if n not in rows]
    if missing:
        raise UsageError(f"trial {missing[0]!r} has no rows in the study's episode log")
    results: dict[str, Check] = {}
    lock = threading.Lock()
    queue = list(names)

    def worker(tmp: Path) -> None:
        while True:
            with lock:
                if not queue:
                    return
                name = queue.pop(0)
            trial, out = by_name[name], tmp / name
            if episodes is not None and episodes < trial.episodes:
                trial = replace(trial, episodes=episodes)
            t0 = time.monotonic()
            with open(tmp / f"{name}.log", "w") as log:
                proc = subprocess.Popen(_train_command(study, trial, tmp), stdout=log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, preexec_fn=die_with_parent)
                try:
                    rc = proc.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=10)
                    rc = None
            if rc == 0:
                check = compare(name, header, rows[name], out / "episodes.csv")
            else:
                tail = (tmp / f"{name}.log").read_text(errors="replace").strip().splitlines()[-1:] or [""]
                check = Check(name, 0, f"the rerun failed ({'timed out' if rc is None else f'exit {rc}'}): {tail[0]}")
            check.seconds = time.monotonic() - t0
            with lock:
                results[name] = check
                print(f"[replay-check] {check.line()}", file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory(prefix="fk-replay-check-") as tmp:
        threads = [threading.Thread(target=worker, args=(Path(tmp),), daemon=True) for _ in range(jobs)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout_s * len(names) + 60)
    return [results[n] for n in names if n in results]


def _recorded_platform(out: Path) -> dict | None:
    """The platform of the study's last session in DIR/timing.json (None when there is none)."""
    try:
        sessions = json.loads((out / "timing.json").read_text()).get("sessions", [])
    except (OSError, ValueError, AttributeError):
        return None
    recorded = [s.get("platform") for s in sessions if isinstance(s, dict) and isinstance(s.get("platform"), dict)]
    return recorded[-1] if recorded else None


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog="freekick replay-check", description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path, help="a study directory (study.json + episodes.csv or episodes.csv.gz)")
    ap.add_argument("--trials", nargs="+", default=None, metavar="NAME",
                    help="trials to rerun, e.g. exp1_trial00 (default: the first trial of every experiment)")
    ap.add_argument("--episodes", type=int, default=None, metavar="K",
                    help="rerun only the first K episodes of each trial and compare those rows (a quick check)")
    ap.add_argument("--jobs", type=int, default=2, help="trials rerun at once (default 2)")
    ap.add_argument("--trial-timeout", type=float, default=1800.0, help="seconds one rerun may take (default 1800)")
    ap.add_argument("--log-level", default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = _parser().parse_args(argv)
        setup_logging("replay-check", ns.log_level)
        if ns.jobs < 1:
            raise UsageError(f"--jobs must be at least 1, got {ns.jobs}")
        if ns.episodes is not None and ns.episodes < 1:
            raise UsageError(f"--episodes must be at least 1, got {ns.episodes}")
        if not ns.trial_timeout > 0:
            raise UsageError(f"--trial-timeout must be positive, got {ns.trial_timeout}")
        from services.study.reproduce import saved_study

        study = saved_study(ns.study)
        names = ns.trials or [RunConfig(experiment=e, trial=0).name for e in study.experiments]
        checks = check_trials(study, list(dict.fromkeys(names)), ns.jobs, ns.trial_timeout, ns.episodes)
        bad = [c for c in checks if c.difference is not None]
        if bad:
            print(f"[replay-check] {compare_line(_recorded_platform(ns.study), platform_record())}", file=sys.stderr)
        print(f"[replay-check] {len(checks) - len(bad)} of {len(names)} trials replay identically", file=sys.stderr)
        return 0 if checks and not bad and len(checks) == len(names) else 1

    return run_cli("freekick replay-check", run)


if __name__ == "__main__":
    sys.exit(main())
