"""``freekick reproduce``: the paper's study (experiments x trials x episodes), figures, claims, report.

One router (hosted in this process's own zenoh session) carries every run; each (experiment, trial)
pair plays under its own run id, in a ``freekick train`` child of its own or, packed with up to
``--games`` consecutive trials of its experiment, as one game of a batched child
(services.study.packing); ``--jobs`` children at once.  The study is
resumable: a finished trial (its ``summary.json`` says complete and its CSV has every episode) is
never rerun; a half-done trial is restarted from scratch (its partial log is kept aside as
``episodes.partial.csv``), so the merged ``DIR/episodes.csv`` never loses or duplicates an episode.

The study's parameters are a :class:`services.run_config.StudyConfig`; each trial is one of its
:meth:`~services.run_config.StudyConfig.trial_runs`, passed to its ``freekick train`` child as flags.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from common import outlock
from common.auth import OBSERVER, RUN_ROLES, UPLINK, AuthError, BusAuth, CredentialStore
from common.bus import close_quietly, free_tcp_port
from common.router import start_router
from common.runtime import ArgumentParser, UsageError, die_with_parent, run_cli, setup_logging, stop_processes
from services.run_config import BUSES, RunConfig, StudyConfig, add_run_arguments, run_config_from_args
from services.study.launcher import available_cpus
from services.study.packing import Unit, pack_trials, unit_flags, unit_name

DEFAULT_SEED = 2011
QUICK = {"trials": 2, "episodes": 100, "jobs": 2, "games": 2}
#: trials per batched run of the full study: an experiment's ten in one run (docs/benchmarks.md)
DEFAULT_GAMES = 10


def _count_rows(path: Path) -> int:
    try:
        with open(path, newline="") as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except FileNotFoundError:
        return 0


def trial_complete(d: Path, episodes: int) -> bool:
    """A trial is complete when its summary says so and its CSV holds every episode exactly once."""
    try:
        summary = json.loads((d / "summary.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return False
    if not summary.get("complete", False) or int(summary.get("episodes", -1)) != episodes:
        return False
    try:
        with open(d / "episodes.csv", newline="") as fh:
            eps = [int(r["episode"]) for r in csv.DictReader(fh)]
    except (FileNotFoundError, KeyError, ValueError):
        return False
    return len(eps) == episodes and len(set(eps)) == episodes


class Study:
    """Runs the trials of a :class:`StudyConfig` on one router, ``jobs`` at a time, with one progress line."""

    def __init__(self, cfg: StudyConfig, study_id: str | None = None, auth_dir: Path | None = None,
                 bus_config: str | None = None) -> None:
        self.cfg = cfg
        self.auth_dir, self.bus_config = auth_dir, bus_config   # None: an open bus (--insecure-bus)
        # deterministic, so that the run column of episodes.csv replays too (every run has a router
        # of its own, linked to this study's: two studies never share run ids on one bus)
        self.study_id = study_id or f"s{cfg.run.seed}"
        self.runs_dir = cfg.out / "runs"
        self.lock = threading.Lock()
        self.running: dict[str, subprocess.Popen] = {}
        self.failed: list[str] = []
        self.finished: set[str] = set()  # names of complete trials (checked once each, not every second)
        self.stopping = threading.Event()
        self.cpus = sorted(available_cpus())
        self.cpu_of: dict[str, int] = {}   # running trial -> the CPU it is pinned to
        self.trials = cfg.trial_runs()

    def _pick_cpu(self, name: str) -> int:
        """The CPU with the fewest pinned runs now (called under the lock)."""
        load = {c: 0 for c in self.cpus}
        for c in self.cpu_of.values():
            load[c] = load.get(c, 0) + 1
        cpu = min(self.cpus, key=lambda c: (load[c], c))
        self.cpu_of[name] = cpu
        return cpu

    def trial_dir(self, trial: RunConfig) -> Path:
        return self.runs_dir / trial.name

    def pending(self) -> list[RunConfig]:
        todo = []
        for trial in self.trials:
            if trial_complete(self.trial_dir(trial), trial.episodes):
                self.finished.add(trial.name)
            else:
                todo.append(trial)
        return todo

    def run_id(self, trial: RunConfig) -> str:
        return f"{self.study_id}-e{trial.experiment}t{trial.trial}"[:64]

    def _command(self, unit: Unit, endpoint: str, cpu: int | None = None) -> list[str]:
        bus = ["--uplink", endpoint] if self.cfg.bus == "linked" else ["--connect", endpoint]
        cmd = [sys.executable, "-m", "services.cli", "train", *unit_flags(unit, self.runs_dir, self.run_id),
               *bus, "--progress", "0", "--fresh", "--lowlatency"]
        if cpu is not None:
            cmd += ["--cpu", str(cpu)]
        cmd += ["--auth-dir", str(self.auth_dir)] if self.auth_dir is not None else ["--insecure-bus"]
        return cmd + (["--bus-config", self.bus_config] if self.bus_config else [])

    def _prepare(self, trial: RunConfig) -> None:
        d = self.trial_dir(trial)
        if d.exists():  # a half-done trial: keep its partial log aside, start clean
            partial = d / "episodes.csv"
            if partial.exists():
                shutil.move(str(partial), str(d / "episodes.partial.csv"))
            for name in ("summary.json",):
                (d / name).unlink(missing_ok=True)
            for state in d.glob("state_*.json*"):
                state.unlink()
        d.mkdir(parents=True, exist_ok=True)

    def _run_one(self, unit: Unit, endpoint: str) -> None:
        for trial in unit:
            self._prepare(trial)
        name = unit_name(unit)
        unit_dir = self.runs_dir / name
        unit_dir.mkdir(parents=True, exist_ok=True)
        log_path = unit_dir / "train.log"
        with self.lock:
            cpu = self._pick_cpu(name) if self.cfg.pin else None
        with open(log_path, "w") as log_fh:
            proc = subprocess.Popen(self._command(unit, endpoint, cpu), stdout=log_fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, preexec_fn=die_with_parent)
            with self.lock:
                for trial in unit:
                    self.running[trial.name] = proc
            try:
                # a batched run plays its games at once: the bound of one trial holds for it
                rc = proc.wait(timeout=self.cfg.trial_timeout_s)
            except subprocess.TimeoutExpired:
                _stop(proc)
                rc = -1
            finally:
                with self.lock:
                    for trial in unit:
                        self.running.pop(trial.name, None)
                    self.cpu_of.pop(name, None)
        for trial in unit:
            complete = trial_complete(self.trial_dir(trial), trial.episodes)
            with self.lock:
                if complete:
                    self.finished.add(trial.name)
                elif not self.stopping.is_set():
                    self.failed.append(f"{trial.name} (exit {rc}; see {log_path})")

    def run(self, endpoint: str, progress: bool = True) -> None:
        todo = self.pending()
        total_eps = sum(s.episodes for s in self.trials)
        done_before = sum(s.episodes for s in self.trials if s not in todo)
        queue = pack_trials(todo, self.cfg.games)
        threads: list[threading.Thread] = []
        t0 = time.monotonic()
        last_print = 0.0
        while (queue or any(t.is_alive() for t in threads)) and not self.stopping.is_set():
            threads = [t for t in threads if t.is_alive()]
            while queue and len(threads) < self.cfg.jobs and not self.stopping.is_set():
                unit = queue.pop(0)
                t = threading.Thread(target=self._run_one, args=(unit, endpoint), daemon=True)
                t.start()
                threads.append(t)
            if progress and time.monotonic() - last_print >= 1.0:
                last_print = time.monotonic()
                self._progress(todo, total_eps, done_before, t0)
            time.sleep(0.2)
        for t in threads:
            t.join(timeout=15)
        if progress:
            self._progress(todo, total_eps, done_before, t0, final=True)

    def _progress(self, todo: list[RunConfig], total: int, before: int, t0: float, final: bool = False) -> None:
        with self.lock:
            finished, running_names = set(self.finished), set(self.running)
        now_done = before + sum(s.episodes if s.name in finished else
                                min(s.episodes, _count_rows(self.trial_dir(s) / "episodes.csv"))
                                for s in todo if s.name in finished or s.name in running_names)
        complete = len(finished)
        elapsed = time.monotonic() - t0
        rate = (now_done - before) / elapsed if elapsed > 0 else 0.0
        eta = (total - now_done) / rate if rate > 0 else float("nan")
        with self.lock:
            running = ", ".join(sorted(self.running)) or "-"   # trials (a batched run's all)
        line = (f"[reproduce] trials {complete}/{len(self.trials)} | episodes {now_done}/{total} "
                f"({100 * now_done / max(1, total):.0f}%) | {rate:.1f} ep/s | elapsed {elapsed:.0f}s"
                f"{'' if eta != eta else f' | ETA {eta:.0f}s'} | running: {running}")
        end = "\n" if final or not sys.stderr.isatty() else "\r"
        print(line[:200].ljust(120) if end == "\r" else line, end=end, file=sys.stderr, flush=True)

    def stop(self) -> None:
        self.stopping.set()
        with self.lock:
            procs = list({id(p): p for p in self.running.values()}.values())   # a batch runs several trials
        for p in procs:
            _stop(p)


def _stop(proc: subprocess.Popen, grace: float = 10.0) -> None:
    """SIGTERM the launcher (it stops its own services), then SIGKILL after ``grace``."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)


def merge_episodes(cfg: StudyConfig, runs_dir: Path, dest: Path) -> int:
    """Concatenate the complete trials' logs into ``dest`` (atomic rename); returns the row count."""
    rows: list[dict] = []
    fields: list[str] | None = None
    for trial in cfg.trial_runs():
        d = runs_dir / trial.name
        if not trial_complete(d, trial.episodes):
            continue
        with open(d / "episodes.csv", newline="") as fh:
            reader = csv.DictReader(fh)
            fields = fields or reader.fieldnames
            rows.extend(reader)
    if fields is None:
        return 0
    rows.sort(key=lambda r: (int(r["experiment"]), int(r["trial"]), int(r["episode"])))
    tmp = dest.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, dest)
    return len(rows)


def default_jobs(pin: bool) -> int:
    """Runs at once: one pinned run per CPU (a pinned run keeps its CPU busy by itself; two per CPU
    measured 10% slower), or 3 unpinned (measured best of 2, 3 and 4 on 2 cores)."""
    return len(available_cpus()) if pin else 3


def _parser() -> ArgumentParser:
    ap = ArgumentParser(prog="freekick reproduce", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="study directory (resumable)")
    ap.add_argument("--trials", type=int, default=None, help="trials per experiment (default 10)")
    ap.add_argument("--episodes", type=int, default=None, help="episodes per trial (default 2000)")
    ap.add_argument("--experiments", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--jobs", type=int, default=None,
                    help="runs at once (default: 1 per CPU with --pin, 3 without; docs/reproduce.md has the measurements)")
    ap.add_argument("--games", type=int, default=None,
                    help=f"trials per run: up to N consecutive trials of an experiment play as the games of one "
                         f"batched run (default {DEFAULT_GAMES}, {QUICK['games']} with --quick; 1: a run per trial)")
    ap.add_argument("--quick", action="store_true",
                    help=f"smoke preset (about a minute): {QUICK['trials']} trials x {QUICK['episodes']} episodes")
    add_run_arguments(ap, "seed", "defender_strength", "goalie_strength", "fullstate", "opponents", "defender_args",
                      "goalie_args", seed=DEFAULT_SEED)
    ap.add_argument("--bus", choices=BUSES, default="linked",
                    help="linked (default): each run hosts its own router, linked to the study router; "
                         "shared: every run's processes are clients of the study router")
    ap.add_argument("--pin", action=argparse.BooleanOptionalAction, default=True,
                    help="pin each run's processes to one CPU, runs spread over the CPUs (default on)")
    ap.add_argument("--listen", default=None, help="router endpoint (default: a free loopback port)")
    ap.add_argument("--no-figures", action="store_true", help="run the trials only")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: redraw the figures, claims and REPORT from DIR/episodes.csv")
    ap.add_argument("--view", action="store_true", help="start the browser viewer on the study's runs, print its URL")
    ap.add_argument("--insecure-bus", action="store_true", default=os.environ.get("FK_INSECURE_BUS") == "1",
                    help="open bus: no credentials, no access control (also FK_INSECURE_BUS=1)")
    ap.add_argument("--bus-config", default=os.environ.get("ZENOH_CONFIG"), metavar="FILE",
                    help="zenoh config (JSON5) of every process; the project's settings win (default $ZENOH_CONFIG)")
    ap.add_argument("--log-level", default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = _parser().parse_args(argv)
        setup_logging("reproduce", ns.log_level)
        preset = QUICK if ns.quick else {"trials": 10, "episodes": 2000, "jobs": default_jobs(ns.pin),
                                         "games": DEFAULT_GAMES}
        if ns.report_only:  # describe the study that wrote DIR, not the defaults
            saved = _saved_study(ns.out)
            ns.trials = saved.get("trials") if ns.trials is None else ns.trials
            ns.episodes = saved.get("episodes") if ns.episodes is None else ns.episodes
            ns.experiments = saved.get("experiments", ns.experiments)
            ns.defender_strength = saved.get("defender_strength", ns.defender_strength)
            ns.goalie_strength = saved.get("goalie_strength", ns.goalie_strength)
            ns.opponents = saved.get("opponents", "planner")   # a study from before the opponent models
            ns.defender_args = saved.get("defender_args", ns.defender_args)
            ns.goalie_args = saved.get("goalie_args", ns.goalie_args)
        cfg = StudyConfig(out=ns.out, experiments=tuple(sorted(set(ns.experiments))),
                          trials=_given(ns.trials, preset["trials"]), jobs=_given(ns.jobs, preset["jobs"]),
                          games=_given(ns.games, preset["games"]),
                          run=run_config_from_args(ns, episodes=_given(ns.episodes, preset["episodes"])),
                          bus=ns.bus, pin=ns.pin)
        if ns.report_only:
            if not (cfg.out / "episodes.csv").is_file():
                raise UsageError(f"{cfg.out / 'episodes.csv'} does not exist: nothing to report")
            from services.study.report import write_outputs

            print(f"[reproduce] {write_outputs(cfg, 0.0)}", file=sys.stderr)
            return 0
        return run_study(cfg, listen=ns.listen, figures=not ns.no_figures, view=ns.view, insecure=ns.insecure_bus,
                         bus_config=ns.bus_config)

    return run_cli("freekick reproduce", run)


def _given(value: int | None, preset: int) -> int:
    """A flag's value, or the preset's when the flag was not given (0 is given: StudyConfig refuses it)."""
    return preset if value is None else value


def run_study(cfg: StudyConfig, listen: str | None = None, figures: bool = True, view: bool = False,
              insecure: bool = False, bus_config: str | None = None) -> int:
    with outlock.hold(cfg.out, ".study.lock", "freekick reproduce"):   # one study per --out
        return _run_study(cfg, listen, figures, view, insecure, bus_config)


def _run_study(cfg: StudyConfig, listen: str | None, figures: bool, view: bool, insecure: bool,
               bus_config: str | None) -> int:
    _check_study_file(cfg)
    endpoint = listen or f"tcp/127.0.0.1:{free_tcp_port()}"
    study = Study(cfg, bus_config=bus_config)
    # fresh credentials for every run of the study (its roles, and its router's uplink to this one)
    store = None if insecure else study_credentials(study)
    router = start_router([endpoint], lowlatency=True,  # every run's processes use lowlatency too
                          auth=BusAuth(users_file=store.users_file) if store else None, base_config=bus_config)
    study.auth_dir = store.root if store else None
    viewer = None
    if view:   # the browser viewer follows the study's running trials (services/viewer/beside.py)
        from services.viewer.beside import ViewerError, start_beside
        try:
            # any user of the study's users file may look in on every run of it: one trial's observer
            seen = store.flags(study.run_id(cfg.trial_runs()[0]), OBSERVER) if store is not None else []
            viewer, url = start_beside(None, endpoint, lowlatency=True, follow=f"{study.study_id}-", bus_args=seen)
        except ViewerError as exc:
            close_quietly(router)
            raise UsageError(str(exc)) from None
        print(f"[reproduce] watch the trials at {url}", file=sys.stderr, flush=True)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def on_signal(signum, frame):
        print("\n[reproduce] stopping: every child gets SIGTERM; finished trials are kept", file=sys.stderr)
        study.stop()

    for s in previous:
        signal.signal(s, on_signal)
    t0 = time.monotonic()
    try:
        study.run(endpoint)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if viewer is not None:
            stop_processes([viewer])
        close_quietly(router)
    wall = time.monotonic() - t0
    n = merge_episodes(cfg, study.runs_dir, cfg.out / "episodes.csv")
    _write_timing(cfg, wall, n)
    if study.stopping.is_set():
        print(f"[reproduce] interrupted after {wall:.0f} s; {n} episodes kept; rerun the same command to resume",
              file=sys.stderr)
        return 130
    if study.failed:
        print("[reproduce] failed trials: " + "; ".join(study.failed), file=sys.stderr)
    if figures and n:
        from services.study.report import write_outputs

        write_outputs(cfg, wall)
    print(f"[reproduce] {n} episodes in {cfg.out / 'episodes.csv'}; wall time {wall:.0f} s", file=sys.stderr)
    return 1 if study.failed else 0


def study_credentials(study: Study) -> CredentialStore:
    """A fresh credential store in DIR/auth for every run of the study (common.auth)."""
    runs = {study.run_id(trial): (*RUN_ROLES, UPLINK, OBSERVER) for trial in study.cfg.trial_runs()}
    try:
        return CredentialStore.create(study.cfg.out / "auth", runs)
    except AuthError as exc:
        raise UsageError(str(exc)) from None


def _saved_study(out: Path) -> dict:
    try:
        return json.loads((out / "study.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def _check_study_file(cfg: StudyConfig) -> None:
    """Refuse to mix studies: a directory remembers the parameters it was started with."""
    path = cfg.out / "study.json"
    record = json.loads(json.dumps(cfg.record()))   # as study.json holds it (tuples as lists)
    mine = {k: record[k] for k in ("experiments", "trials", "episodes", "seed", "defender_strength",
                                   "goalie_strength", "fullstate", "opponents", "defender_args", "goalie_args")}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError:
            old = None
        if old is not None:
            keys = ("episodes", "seed", "defender_strength", "goalie_strength", "fullstate", "opponents",
                    "defender_args", "goalie_args")
            old = {"opponents": "planner", "defender_args": [], "goalie_args": [], **old}   # older study files
            same_runs = {k: old.get(k) for k in keys} == {k: mine[k] for k in keys}
            if not same_runs:
                raise UsageError(f"{cfg.out} holds a study with other parameters ({path}); use another --out")
    path.write_text(json.dumps(mine, indent=2))


def _write_timing(cfg: StudyConfig, wall: float, episodes: int) -> None:
    path = cfg.out / "timing.json"
    history = []
    if path.exists():
        try:
            history = json.loads(path.read_text()).get("sessions", [])
        except json.JSONDecodeError:
            history = []
    history.append({"wall_s": round(wall, 1), "episodes_total": episodes, "jobs": cfg.jobs, "games": cfg.games,
                    "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S")})
    path.write_text(json.dumps({"sessions": history, "config": cfg.record()}, indent=2, default=str))


if __name__ == "__main__":
    sys.exit(main())
