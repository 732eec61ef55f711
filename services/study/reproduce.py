"""``freekick reproduce``: the paper's study (experiments x trials x episodes), figures, claims, report.

The trials run in units (:data:`Unit`) on an :class:`Executor`.  A unit is one ``freekick train``
child: one trial, or up to ``--games`` trials (of any experiments) played as the games of one batched
run (:mod:`services.study.packing`); by default one unit per job (``--jobs``) holds an even share of
the pending trials.  The local executor (the default): one router (hosted
in this process's own zenoh session) carries every run, each trial under its own run id, ``--jobs``
children at once.  With ``--scheduler`` the units go to the workers of a Dask cluster instead
(:mod:`services.study.cluster`, docs/cluster.md).  With ``--tls`` there is no study router: every
unit is a ``freekick train --tls`` run on a mutual-TLS bus of its own (the same rows).  The study is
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
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Protocol

from common import outlock
from common.auth import OBSERVER, RUN_ROLES, UPLINK, AuthError, BusAuth, CredentialStore
from common.batch import MAX_GAMES
from common.bus import close_quietly, free_tcp_port
from common.router import start_router
from common.runtime import ArgumentParser, UsageError, die_with_parent, run_cli, setup_logging, stop_processes
from services.run_config import (
    BUSES,
    ConfigError,
    RunConfig,
    StudyConfig,
    add_run_arguments,
    run_config_from_args,
)
from services.study.cluster import Scheduler, check_cluster_flags, parse_scheduler
from services.study.launcher import available_cpus
from services.study.packing import Unit, pack_trials, unit_flags, unit_name
from services.study.provenance import platform_record

DEFAULT_SEED = 2011
QUICK = {"trials": 2, "episodes": 100, "jobs": 2, "games": 2}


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


class Executor(Protocol):
    """Where a study's units run: :class:`LocalExecutor` (here, on the study router) or
    :class:`services.study.cluster.DaskExecutor` (on the workers of a Dask cluster).

    ``run_unit`` runs one unit to its end and leaves each trial's files in its directory under
    ``Study.runs_dir`` only as a finished run writes them; it returns, for each trial, how its run
    ended (``"exit 0"``, ``"timed out"``, ...), which the study quotes for a trial that is not complete.
    ``stop`` (from a signal handler) makes every ``run_unit`` return soon.
    """

    slots: int   # units in flight at once

    def run_unit(self, unit: Unit) -> dict[str, str]: ...

    def stop(self) -> None: ...


def prepare_trial_dir(d: Path) -> None:
    """Make ``d`` ready for a fresh run of its trial: a half-done trial's log is kept aside as
    ``episodes.partial.csv``, its summary and learner states go (its rows are never reused)."""
    if d.exists():
        partial = d / "episodes.csv"
        if partial.exists():
            shutil.move(str(partial), str(d / "episodes.partial.csv"))
        (d / "summary.json").unlink(missing_ok=True)
        for state in d.glob("state_*.json*"):
            state.unlink()
    d.mkdir(parents=True, exist_ok=True)


def train_command(unit: Unit, runs_dir: Path, run_id: Callable[[RunConfig], str], endpoint: str | None = None,
                  bus: str = "linked", auth_dir: Path | None = None, insecure: bool = False,
                  bus_config: str | None = None, cpu: int | None = None, tls: bool = False) -> list[str]:
    """The ``freekick train`` command of one unit: its trials' directories under ``runs_dir``, their
    run ids ``run_id(trial)`` (a batched run for a unit of several: services.study.packing.unit_flags).

    ``endpoint``: the study router the run links its own router to (``bus`` "linked": ``--uplink``)
    or joins (``--connect``); None: the run hosts its own router and links to nothing (a Dask worker).
    ``auth_dir``: the study's credential store; without it the run writes fresh credentials of its
    own (common.auth), or none with ``insecure``.  ``tls``: the run hosts its own mutual-TLS bus with
    certificates the launcher makes for it (``freekick train --tls``; no ``endpoint``, no ``auth_dir``).
    """
    cmd = [sys.executable, "-m", "services.cli", "train", *unit_flags(unit, runs_dir, run_id),
           "--progress", "0", "--fresh", "--lowlatency"]
    if endpoint is not None:
        cmd += ["--uplink" if bus == "linked" else "--connect", endpoint]
    if cpu is not None:
        cmd += ["--cpu", str(cpu)]
    if tls:
        cmd += ["--tls"]
    elif auth_dir is not None:
        cmd += ["--auth-dir", str(auth_dir)]
    elif insecure:
        cmd += ["--insecure-bus"]
    return cmd + (["--bus-config", bus_config] if bus_config else [])


class Study:
    """Runs the trials of a :class:`StudyConfig`, unit by unit on an :class:`Executor`, with one progress line."""

    def __init__(self, cfg: StudyConfig, study_id: str | None = None, auth_dir: Path | None = None,
                 bus_config: str | None = None) -> None:
        self.cfg = cfg
        self.auth_dir, self.bus_config = auth_dir, bus_config   # None: an open bus (--insecure-bus)
        # deterministic, so that the run column of episodes.csv replays too (every run has a router
        # of its own, linked to this study's: two studies never share run ids on one bus)
        self.study_id = study_id or f"s{cfg.run.seed}"
        self.runs_dir = cfg.out / "runs"
        self.lock = threading.Lock()
        self.active: set[str] = set()    # trials of the units in flight
        self.failed: list[str] = []
        self.finished: set[str] = set()  # names of complete trials (checked once each, not every second)
        self.stopping = threading.Event()
        self.executor: Executor | None = None
        self.trials = cfg.trial_runs()
        self.games = cfg.games   # trials per unit of this session (units(): the default's is computed there)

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

    def units(self, todo: list[RunConfig]) -> list[Unit]:
        """The run units of the pending trials, in study order, up to ``cfg.packing_games`` of them
        each (services.study.packing)."""
        self.games = self.cfg.packing_games(len(todo))
        return pack_trials(todo, self.games)

    def run_id(self, trial: RunConfig) -> str:
        return f"{self.study_id}-e{trial.experiment}t{trial.trial}"[:64]

    def _run_unit(self, executor: Executor, unit: Unit) -> None:
        names = [trial.name for trial in unit]
        for trial in unit:
            prepare_trial_dir(self.trial_dir(trial))
        with self.lock:
            self.active.update(names)
        try:
            ended = executor.run_unit(unit)
        finally:
            with self.lock:
                self.active.difference_update(names)
        for trial in unit:
            complete = trial_complete(self.trial_dir(trial), trial.episodes)
            with self.lock:
                if complete:
                    self.finished.add(trial.name)
                elif not self.stopping.is_set():
                    how = ended.get(trial.name, "no result")
                    self.failed.append(f"{trial.name} ({how}; see {self.runs_dir / unit_name(unit) / 'train.log'})")

    def run(self, executor: Executor, progress: bool = True) -> None:
        self.executor = executor
        todo = self.pending()
        total_eps = sum(s.episodes for s in self.trials)
        done_before = sum(s.episodes for s in self.trials if s not in todo)
        queue = self.units(todo)
        threads: list[threading.Thread] = []
        t0 = time.monotonic()
        last_print = 0.0
        while (queue or any(t.is_alive() for t in threads)) and not self.stopping.is_set():
            threads = [t for t in threads if t.is_alive()]
            while queue and len(threads) < executor.slots and not self.stopping.is_set():
                t = threading.Thread(target=self._run_unit, args=(executor, queue.pop(0)), daemon=True)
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
            finished, running_names = set(self.finished), set(self.active)
        now_done = before + sum(s.episodes if s.name in finished else
                                min(s.episodes, _count_rows(self.trial_dir(s) / "episodes.csv"))
                                for s in todo if s.name in finished or s.name in running_names)
        complete = len(finished)
        elapsed = time.monotonic() - t0
        rate = (now_done - before) / elapsed if elapsed > 0 else 0.0
        eta = (total - now_done) / rate if rate > 0 else float("nan")
        running = ", ".join(sorted(running_names)) or "-"
        line = (f"[reproduce] trials {complete}/{len(self.trials)} | episodes {now_done}/{total} "
                f"({100 * now_done / max(1, total):.0f}%) | {rate:.1f} ep/s | elapsed {elapsed:.0f}s"
                f"{'' if eta != eta else f' | ETA {eta:.0f}s'} | running: {running}")
        end = "\n" if final or not sys.stderr.isatty() else "\r"
        print(line[:200].ljust(120) if end == "\r" else line, end=end, file=sys.stderr, flush=True)

    def stop(self) -> None:
        self.stopping.set()
        if self.executor is not None:
            self.executor.stop()


class LocalExecutor:
    """Runs each unit as one ``freekick train`` child of this process whose router links to the study
    router at ``endpoint`` (None with ``cfg.tls``: each run on its own mutual-TLS bus, linked to nothing);
    ``cfg.jobs`` units at once, each run pinned to a CPU (``cfg.pin``)."""

    def __init__(self, study: Study, endpoint: str | None) -> None:
        self.study, self.endpoint = study, endpoint
        self.slots = study.cfg.jobs
        self.lock = threading.Lock()
        self.running: dict[str, subprocess.Popen] = {}
        self.cpus = sorted(available_cpus())
        self.cpu_of: dict[str, int] = {}   # running unit -> the CPU it is pinned to

    def _pick_cpu(self, name: str) -> int:
        """The CPU with the fewest pinned runs now (called under the lock)."""
        load = {c: 0 for c in self.cpus}
        for c in self.cpu_of.values():
            load[c] = load.get(c, 0) + 1
        cpu = min(self.cpus, key=lambda c: (load[c], c))
        self.cpu_of[name] = cpu
        return cpu

    def command(self, unit: Unit, cpu: int | None = None) -> list[str]:
        s = self.study
        return train_command(unit, s.runs_dir, s.run_id, self.endpoint, s.cfg.bus, s.auth_dir, s.auth_dir is None,
                             s.bus_config, cpu, tls=s.cfg.tls)

    def run_unit(self, unit: Unit) -> dict[str, str]:
        """One child for the unit (a batched run for several trials: its games end together)."""
        name = unit_name(unit)
        with self.lock:
            cpu = self._pick_cpu(name) if self.study.cfg.pin else None
        log_dir = self.study.runs_dir / name   # a one-trial unit's is its trial's directory
        log_dir.mkdir(parents=True, exist_ok=True)
        with open(log_dir / "train.log", "w") as log_fh:   # the child keeps its copy
            proc = subprocess.Popen(self.command(unit, cpu), stdout=log_fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, preexec_fn=die_with_parent)
        with self.lock:
            self.running[name] = proc
        ended = self._wait(name, proc, time.monotonic() + self.study.cfg.trial_timeout_s)
        return {trial.name: ended for trial in unit}

    def _wait(self, name: str, proc: subprocess.Popen, deadline: float) -> str:
        try:
            rc = proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            return f"exit {rc}"
        except subprocess.TimeoutExpired:
            _stop(proc)
            return f"timed out after {self.study.cfg.trial_timeout_s:.0f} s"
        finally:
            with self.lock:
                self.running.pop(name, None)
                self.cpu_of.pop(name, None)

    def stop(self) -> None:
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
                    help="runs at once (default: 1 per CPU with --pin, 3 without; docs/reproduce.md has the "
                         "measurements); with --scheduler only the default packing's number of runs (default: "
                         "local:N's N)")
    ap.add_argument("--games", type=int, default=None,
                    help=f"trials per run: up to N trials (of any experiments) play as the games of one batched "
                         f"run (default: the pending trials spread over --jobs runs, at most {MAX_GAMES}; "
                         f"{QUICK['games']} with --quick; 1: a run per trial)")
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
    ap.add_argument("--scheduler", type=parse_scheduler, default=None, metavar="tcp://HOST:PORT|local:N",
                    help="run the units on a Dask cluster: a running scheduler, or a LocalCluster of N worker "
                         "processes here (needs freekick[cluster]; docs/cluster.md)")
    ap.add_argument("--no-figures", action="store_true", help="run the trials only")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: redraw the figures, claims and REPORT from DIR/episodes.csv and DIR/study.json")
    ap.add_argument("--view", action="store_true", help="start the browser viewer on the study's runs, print its URL")
    ap.add_argument("--insecure-bus", action="store_true", default=os.environ.get("FK_INSECURE_BUS") == "1",
                    help="open bus: no credentials, no access control (also FK_INSECURE_BUS=1)")
    ap.add_argument("--tls", action="store_true",
                    help="mutual TLS per role: every run hosts its own bus on tls/ with fresh certificates "
                         "(freekick train --tls), linked to no study router (docs/deployment.md)")
    ap.add_argument("--bus-config", default=os.environ.get("ZENOH_CONFIG"), metavar="FILE",
                    help="zenoh config (JSON5) of every process; the project's settings win (default $ZENOH_CONFIG)")
    ap.add_argument("--log-level", default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = _parser().parse_args(argv)
        setup_logging("reproduce", ns.log_level)
        if ns.scheduler is not None and not ns.report_only:
            check_cluster_flags(ns.scheduler, view=ns.view, listen=ns.listen)
        if ns.tls and not ns.report_only:
            check_tls_flags(ns)
        jobs = default_jobs(ns.pin) if ns.scheduler is None else (ns.scheduler.local_workers or default_jobs(ns.pin))
        preset = QUICK if ns.quick else {"trials": 10, "episodes": 2000, "jobs": jobs, "games": None}
        if ns.report_only:  # describe the study that wrote DIR (its study.json), not the defaults
            saved = saved_study(ns.out)
            cfg = replace(saved, trials=_given(ns.trials, saved.trials),
                          run=replace(saved.run, episodes=_given(ns.episodes, saved.run.episodes)))
            if not (cfg.out / "episodes.csv").is_file():
                raise UsageError(f"{cfg.out / 'episodes.csv'} does not exist: nothing to report")
            from services.study.report import write_outputs

            print(f"[reproduce] {write_outputs(cfg, None)}", file=sys.stderr)
            return 0
        cfg = StudyConfig(out=ns.out, experiments=tuple(sorted(set(ns.experiments))),
                          trials=_given(ns.trials, preset["trials"]), jobs=_given(ns.jobs, preset["jobs"]),
                          games=_given(ns.games, preset["games"]),
                          run=run_config_from_args(ns, episodes=_given(ns.episodes, preset["episodes"])),
                          bus=ns.bus, pin=ns.pin, tls=ns.tls)
        return run_study(cfg, listen=ns.listen, figures=not ns.no_figures, view=ns.view, insecure=ns.insecure_bus,
                         bus_config=ns.bus_config, scheduler=ns.scheduler)

    return run_cli("freekick reproduce", run)


def check_tls_flags(ns: argparse.Namespace) -> None:
    """Refuse what ``--tls`` contradicts: an open bus, and what needs the study router (none with ``--tls``)."""
    clash = [flag for flag, given in (("--insecure-bus", ns.insecure_bus), ("--view", ns.view),
                                      ("--listen", ns.listen is not None)) if given]
    if clash:
        raise UsageError(f"--tls runs every trial on a bus of its own, with no study router: it does not go with "
                         f"{clash[0]}")


def _given(value: int | None, preset: int | None) -> int | None:
    """A flag's value, or the preset's when the flag was not given (0 is given: StudyConfig refuses it)."""
    return preset if value is None else value


def run_study(cfg: StudyConfig, listen: str | None = None, figures: bool = True, view: bool = False,
              insecure: bool = False, bus_config: str | None = None, scheduler: Scheduler | None = None) -> int:
    """Run the study's pending trials (here, or on the Dask cluster of ``scheduler``), merge, report."""
    with outlock.hold(cfg.out, ".study.lock", "freekick reproduce"):   # one study per --out
        return _run_study(cfg, listen, figures, view, insecure, bus_config, scheduler)


@contextmanager
def local_executor(study: Study, listen: str | None, view: bool, insecure: bool,
                   bus_config: str | None) -> Iterator[LocalExecutor]:
    """The study router (fresh credentials for every run of the study), the viewer with ``view``,
    and the :class:`LocalExecutor` on them; with ``cfg.tls`` no router (every run hosts its own TLS bus)."""
    cfg = study.cfg
    if cfg.tls:
        yield LocalExecutor(study, None)
        return
    endpoint = listen or f"tcp/127.0.0.1:{free_tcp_port()}"
    # fresh credentials for every run of the study (its roles, and its router's uplink to this one)
    store = None if insecure else study_credentials(study)
    router = start_router([endpoint], lowlatency=True,  # every run's processes use lowlatency too
                          auth=BusAuth(users_file=store.users_file) if store else None, base_config=bus_config)
    study.auth_dir = store.root if store else None
    viewer = None
    try:
        if view:   # the browser viewer follows the study's running trials (services/viewer/beside.py)
            from services.viewer.beside import ViewerError, start_beside
            try:
                # any user of the study's users file may look in on every run of it: one trial's observer
                seen = store.flags(study.run_id(cfg.trial_runs()[0]), OBSERVER) if store is not None else []
                viewer, url = start_beside(None, endpoint, lowlatency=True, follow=f"{study.study_id}-",
                                           bus_args=seen)
            except ViewerError as exc:
                raise UsageError(str(exc)) from None
            print(f"[reproduce] watch the trials at {url}", file=sys.stderr, flush=True)
        yield LocalExecutor(study, endpoint)
    finally:
        if viewer is not None:
            stop_processes([viewer])
        close_quietly(router)


def _run_study(cfg: StudyConfig, listen: str | None, figures: bool, view: bool, insecure: bool,
               bus_config: str | None, scheduler: Scheduler | None) -> int:
    _check_study_file(cfg)
    study = Study(cfg, bus_config=bus_config)
    if scheduler is None:
        executor = local_executor(study, listen, view, insecure, bus_config)
    else:
        from services.study.cluster import dask_executor

        executor = dask_executor(scheduler, study, insecure, bus_config)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def on_signal(signum, frame):
        print("\n[reproduce] stopping: every run gets SIGTERM; finished trials are kept", file=sys.stderr)
        study.stop()

    for s in previous:
        signal.signal(s, on_signal)
    t0 = time.monotonic()
    try:
        with executor as ex:
            study.run(ex)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    wall = time.monotonic() - t0
    n = merge_episodes(cfg, study.runs_dir, cfg.out / "episodes.csv")
    _write_timing(cfg, wall, n, "local" if scheduler is None else scheduler.text, study.games)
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


#: study.json's fields that decide the trials' runs (StudyConfig.record(); a study from before the
#: opponent models had the planner opponents).  Not ``tls``: the bus's security changes no row, so a
#: study may resume on another one; study.json keeps the last session's (replay-check reruns on it)
_RUN_FIELDS = ("episodes", "seed", "defender_strength", "goalie_strength", "fullstate", "opponents",
               "defender_args", "goalie_args")
#: what a study.json written before the opponent models (and their knobs) had
_BEFORE_OPPONENT_MODELS = {"opponents": "planner", "defender_args": [], "goalie_args": []}


def saved_study(out: Path) -> StudyConfig:
    """The StudyConfig a study directory was run with (from its study.json)."""
    path = out / "study.json"
    try:
        saved = json.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"{path} does not exist: not a study directory") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(saved, dict):
        raise UsageError(f"{path} does not hold a study's parameters")
    saved = {**_BEFORE_OPPONENT_MODELS, **saved}
    try:
        run = RunConfig(**{k: saved[k] for k in _RUN_FIELDS if k in saved})
        return StudyConfig(out=out, experiments=tuple(saved.get("experiments", (1, 2, 3, 4))),
                           trials=int(saved.get("trials", 10)), run=run, tls=saved.get("tls") is True)
    except (ConfigError, TypeError, ValueError) as exc:
        raise UsageError(f"{path}: {exc}") from None


def _check_study_file(cfg: StudyConfig) -> None:
    """Refuse to mix studies: a directory remembers the parameters it was started with."""
    path = cfg.out / "study.json"
    record = json.loads(json.dumps(cfg.record()))   # as study.json holds it (tuples as lists)
    mine = {k: record[k] for k in ("experiments", "trials", "episodes", "seed", "defender_strength",
                                   "goalie_strength", "fullstate", "opponents", "defender_args", "goalie_args",
                                   "tls")}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError:
            old = None
        if old is not None:
            old = {**_BEFORE_OPPONENT_MODELS, **old}   # older study files
            same_runs = {k: old.get(k) for k in _RUN_FIELDS} == {k: mine[k] for k in _RUN_FIELDS}
            if not same_runs:
                raise UsageError(f"{cfg.out} holds a study with other parameters ({path}); use another --out")
    path.write_text(json.dumps(mine, indent=2))


def _write_timing(cfg: StudyConfig, wall: float, episodes: int, executor: str = "local",
                  games: int | None = None) -> None:
    path = cfg.out / "timing.json"
    history = []
    if path.exists():
        try:
            history = json.loads(path.read_text()).get("sessions", [])
        except json.JSONDecodeError:
            history = []
    history.append({"wall_s": round(wall, 1), "episodes_total": episodes, "jobs": cfg.jobs,
                    "games": cfg.games if games is None else games,
                    "executor": executor,
                    "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                    "platform": platform_record()})   # this process's: a Dask study's workers may differ
    path.write_text(json.dumps({"sessions": history, "config": cfg.record()}, indent=2, default=str))


if __name__ == "__main__":
    sys.exit(main())
