"""``freekick train``: one training run, every service its own OS process on loopback.

    freekick train --experiment N --episodes 2000 --trial K --seed S --out DIR
                   [--fullstate] [--topology embedded|router|peer] [--connect E] [--run-id R]
                   [--opponents trilearn|planner] [--defender-arg A]... [--goalie-arg A]...
                   [--defender-strength X] [--goalie-strength X] [--start-episode K0] [--timeout SECONDS]
                   [--uplink E] [--cpu N] [--frozen] [--max-restarts 3]

The run parameters (``--experiment`` ... ``--frozen``) are a :class:`services.run_config.RunConfig`,
checked once there; :func:`commands` gives each process its part of it as flags, which the
process parses back into a RunConfig.  Bad input of any kind: one line and exit code 2.

Opponents (docs/opponents.md): ``trilearn`` (default) runs services.players.trilearn_defender and
trilearn_goalie (UvA Trilearn Base's rules; their knobs are their own flags, ``--defender-arg`` /
``--goalie-arg`` pass extra ones, e.g. ``--goalie-arg=--dash-power=80``) and the receiver's Trilearn
shot; ``planner`` runs services.players.defender and goalie at ``--defender-strength`` /
``--goalie-strength`` and the receiver's old shot (``--shot farthest``), as before the Trilearn model.

Topologies (how the zenoh bus is hosted):

* ``embedded`` (default): the sim server's own session is the router
  (``--mode router --listen tcp/127.0.0.1:<free port>``), every other process connects to it;
* ``router``: a separate ``python -m common.router`` process, everybody connects as a client;
* ``peer``: the server listens as a peer, the others connect to it as peers (a star);
* ``--connect E``: use an existing router at E (no router started; several runs may share it
  under separate run ids);
* ``--uplink E`` (embedded only): the server's router also links to the router at E, so the run is
  reachable there while its per-cycle traffic stays in its own router (how ``freekick reproduce``
  runs its trials).

Credentials (common.auth, docs/deployment.md): a run that hosts its bus writes fresh per-run zenoh
users and passwords, one 0600 file per role, into DIR/auth and hands each child its file's path
(``--auth-file``; ``--auth-users`` to the process that admits the others, with the ACL).  ``--auth-dir D``
uses an existing store (how ``freekick reproduce`` runs its trials); ``--insecure-bus`` an open bus.
``--tls`` (every topology; not with ``--connect``): mutual TLS per role instead (common.tls): fresh
certificates in DIR/tls, the bus on ``tls/127.0.0.1``, each child given its own bundle with ``--tls-dir``
(the router's bundle to the process hosting a router; the peer topology's listening server and trainer
present their own role's certificate and admit the others by theirs).

``--cpu N`` pins the launcher and every process of the run to CPU N (docs/reproduce.md: a run on
one CPU costs about a quarter less CPU per cycle on a small VM).  Every child gets the lean zenoh
runtime of :data:`common.bus.LEAN_RUNTIME` unless ``ZENOH_RUNTIME`` is set.

The server gets ``--synch --param half_time=-1`` (no half time in a 2000-episode run).  Progress
lines (episodes, pass and score rates of the last 50, cycles/s) come from the trainer on stderr;
the other processes' output goes to DIR/logs/<name>.log.  SIGINT/SIGTERM stops every child cleanly
(SIGTERM, a bounded wait, then SIGKILL); episodes.csv, flushed per episode, survives.

Supervision (docs/services.md, Supervision): a player that dies or exits early is started again
(``--max-restarts`` per role, default 3, after 0.5, 1, 2 s) and rejoins; the trainer replays the
episode in flight.  The server, the router or the trainer dying stops the run with one line naming
the signal and showing that process's last log lines; the same command resumes it.  summary.json
gets ``restarts`` ({role: n}); DIR/logs/pids.json lists the running processes.

Batched games (``--games N``, docs/protocol-extensions.md): one server process simulates N
independent games in lockstep and each role process hosts its agent in all N, one message per role
and cycle for all of them.  Game k plays trial ``--trial`` + k with seed ``--seed`` + k, or, with
``--game-run E:T:S`` given once per game, the k-th one's experiment, trial and seed (how a study packs
any of its trials into one run): the very game ``freekick train --experiment E --trial T --seed S``
plays alone, row for row.  Its output goes to DIR/game-k (or
the k-th ``--game-out``), its run column is what that run alone would log (``--run-id``, else
e<exp>t<T+k>s<S+k>; or the k-th ``--game-run-id``).  DIR/logs holds the processes' logs.

Resume: the learners' state files (DIR/state_kicker.jsonl, DIR/state_receiver.jsonl) and the episode
log make a second ``freekick train`` with the same DIR, experiment and trial continue after the last
logged episode (``--start-episode`` forces a start; ``--fresh`` deletes the old log and states first).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common import outlock
from common.auth import OBSERVER, RUN_ROLES, AuthError, CredentialStore
from common.bus import BusError, free_tcp_port, lean_runtime_env, parse_endpoint
from common.keys import check_run_id
from common.runtime import ArgumentParser, UsageError, die_with_parent, run_cli, stop_processes
from common.tls import TlsStore
from services.run_config import (
    ConfigError,
    GameSpec,
    RunConfig,
    add_game_run_argument,
    add_run_arguments,
    check_at_least,
    check_games,
    flag_type,
    game_run_flags,
    game_runs,
    run_config_from_args,
)

TOPOLOGIES = ("embedded", "router", "peer")
REPO = Path(__file__).resolve().parents[2]


SYNCH_TIMEOUT_MS = 10_000   # the server's wait for a cycle's cmds in a training run
PLAYERS = ("kicker", "receiver", "defender", "goalie")
#: a player may be restarted this many times per role (``--max-restarts``) ...
MAX_RESTARTS = 3
#: ... each after this pause (the n-th restart waits BACKOFF_S[n - 1], the last value beyond)
BACKOFF_S = (0.5, 1.0, 2.0)
#: a player that exits 0 while the trainer runs is early unless the trainer ends within this: at the
#: end of a run the players leave on the trainer's stop a moment before the trainer writes its summary
EARLY_EXIT_GRACE_S = 5.0
PIDS_FILE = "pids.json"   # DIR/logs/pids.json: {name: pid} of the run's processes, rewritten on a (re)start


class LaunchError(Exception):
    """A one-line reason a training run could not be run (a process failed, a timeout)."""


class Interrupted(LaunchError):
    """SIGINT/SIGTERM stopped the run (children stopped, the episode log kept)."""


#: the opponent models' processes (services.run_config.OPPONENTS; docs/opponents.md)
OPPONENT_MODULES = {"trilearn": {"defender": "services.players.trilearn_defender",
                                 "goalie": "services.players.trilearn_goalie"},
                    "planner": {"defender": "services.players.defender", "goalie": "services.players.goalie"}}


@dataclass(frozen=True)
class TrainingConfig:
    """One training run as the launcher runs it: what it plays (``run``) and how its processes are
    hosted (see the module docstring).  ``connect=None`` hosts the bus itself.  Validated on
    construction (ConfigError, one line)."""

    run: RunConfig = field(default_factory=RunConfig)
    out: Path = Path("out")
    run_id: str | None = None             # default e<experiment>t<trial>s<seed>
    connect: str | None = None
    topology: str = "embedded"
    uplink: str | None = None             # embedded topology: the run's hosted router also links to this
    #                                       router (a study's one bus), the lockstep stays in the run's own
    cpu: int | None = None                # pin the launcher and every process of the run to this CPU
    lowlatency: bool | None = None        # zenoh lowlatency transport on every process; None: on when
    #                                       the run hosts its own bus, off with --connect (the router decides)
    start_episode: int | None = None      # the trainer's --start-episode, --setup-cycles, --progress
    setup_cycles: int = 2
    progress: int = 50
    fresh: bool = False
    timeout: float | None = None          # wall-clock bound of the whole run (None: none)
    auth_dir: Path | None = None          # credential store to use (common.auth); None: a fresh one in
    #                                       out/auth, or none with --connect (that router's business)
    insecure_bus: bool = False            # an open bus: no credentials, no ACL
    tls: bool = False                     # mutual TLS per role (common.tls) instead of usrpwd: fresh
    #                                       certificates in out/tls, the bus on tls/ (any topology, no --connect)
    bus_config: str | None = None         # a zenoh config file every process starts from (common.bus)
    max_restarts: int = MAX_RESTARTS      # restarts per player role (a player that dies or exits early)
    server_args: tuple[str, ...] = ()
    python: str = sys.executable
    view: bool = False                    # start freekick view beside the run and print its URL
    games: int | None = None              # N games batched in one set of processes (None: one game)
    game_outs: tuple[str, ...] = ()       # each game's output directory (default out/game-k)
    game_run_ids: tuple[str, ...] = ()    # the run id each game logs (default: its own run's)
    game_specs: tuple[GameSpec, ...] = ()  # what each game plays (--game-run; default game_run(run, k))

    def __post_init__(self) -> None:
        try:
            check_run_id(self.resolved_run_id())
        except ValueError as exc:
            raise ConfigError(f"--run-id: {exc}") from None
        if self.topology not in TOPOLOGIES:
            raise ConfigError(f"--topology must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
        for flag, ep in (("--connect", self.connect), ("--uplink", self.uplink)):
            if ep is not None:
                try:
                    parse_endpoint(ep)
                except BusError as exc:
                    raise ConfigError(f"{flag}: {exc}") from None
        if self.uplink is not None and (self.connect is not None or self.topology != "embedded"):
            raise ConfigError("--uplink needs the embedded topology (the run hosts its router) and no --connect")
        if self.tls and (self.connect is not None or self.uplink is not None or self.insecure_bus
                         or self.auth_dir is not None):
            raise ConfigError("--tls hosts the run's own bus: it does not go with --connect, --uplink, "
                              "--insecure-bus or --auth-dir")
        if self.cpu is not None and self.cpu not in available_cpus():
            raise ConfigError(f"--cpu {self.cpu}: this process may run on CPUs {sorted(available_cpus())} only")
        if self.start_episode is not None:
            check_at_least(self.start_episode, "--start-episode", 0)
        check_at_least(self.setup_cycles, "--setup-cycles", 1)
        check_at_least(self.progress, "--progress", 0)
        check_at_least(self.max_restarts, "--max-restarts", 0)
        object.__setattr__(self, "game_outs", tuple(str(d) for d in self.game_outs))
        object.__setattr__(self, "game_run_ids", tuple(self.game_run_ids))
        object.__setattr__(self, "game_specs", tuple(self.game_specs))
        if self.games is None:
            if self.game_outs or self.game_run_ids or self.game_specs:
                raise ConfigError("--game-out, --game-run-id and --game-run need --games")
            return
        check_games(self.games)
        self.game_runs()   # --game-run once per game
        for flag, given in (("--game-out", self.game_outs), ("--game-run-id", self.game_run_ids)):
            if given and len(given) != self.games:
                raise ConfigError(f"{flag} must be given once per game ({self.games}), got {len(given)}")
        for label in self.game_run_ids:
            try:
                check_run_id(label)
            except ValueError as exc:
                raise ConfigError(f"--game-run-id: {exc}") from None
        if len({str(Path(d).resolve()) for d in self.game_dirs()}) != self.games:
            raise ConfigError("--game-out: every game needs its own directory")

    def resolved_run_id(self) -> str:
        r = self.run
        return self.run_id or f"e{r.experiment}t{r.trial}s{r.seed}"

    def game_runs(self) -> list[RunConfig]:
        """What each game plays: the run itself, or game k of ``--games`` (services.run_config.game_runs)."""
        return game_runs(self.run, self.games, self.game_specs)

    def game_dirs(self) -> list[Path]:
        """Each game's output directory (episodes.csv, summary.json, the learners' states)."""
        if self.games is None:
            return [Path(self.out)]
        return [Path(d) for d in self.game_outs] or [Path(self.out) / f"game-{k}" for k in range(self.games)]

    def game_labels(self) -> list[str]:
        """The run id each game logs: what it would log run alone."""
        if self.game_run_ids:
            return list(self.game_run_ids)
        return [self.run_id or f"e{r.experiment}t{r.trial}s{r.seed}" for r in self.game_runs()]

    def use_lowlatency(self) -> bool:
        return self.connect is None if self.lowlatency is None else bool(self.lowlatency)


def available_cpus() -> set[int]:
    """The CPUs this process may run on (Linux affinity; every CPU elsewhere)."""
    try:
        return set(os.sched_getaffinity(0))
    except AttributeError:
        return set(range(os.cpu_count() or 1))


def pin_to_cpu(cpu: int) -> None:
    """Pin this process (and, by inheritance, every child it starts from now on) to one CPU.

    On a small VM a lockstep run whose six processes share one CPU hands each message over with a
    same-CPU wake-up instead of waking another vCPU: about a quarter less CPU per cycle
    (docs/reproduce.md has the measurements); a study then runs one pinned run per CPU.
    """
    try:
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError) as exc:
        raise LaunchError(f"cannot pin to CPU {cpu}: {exc}") from None


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    for name in ("FK_AUTH_FILE", "FK_AUTH_USERS"):   # each child gets its own file by flag (commands)
        env.pop(name, None)
    return lean_runtime_env(env)


def describe_exit(rc: int) -> str:
    """``"was killed by SIGKILL"`` for a negative return code, ``"exited with code 3"`` otherwise."""
    if rc < 0:
        try:
            return f"was killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"was killed by signal {-rc}"
    return f"exited with code {rc}"


class Supervisor:
    """Starts named child processes, restarts one, and stops them all: SIGTERM, bounded wait, SIGKILL.

    Each child's stdout and stderr go to ``log_dir/<name>.log`` (a restart appends to it), except a
    ``tee_stderr`` child's stderr, which is copied line by line to this process's stderr *and* its
    log (the trainer's progress lines).  :meth:`log_tail` shows the last lines of the child's current
    run only.  ``log_dir/pids.json`` lists the running children's pids (for tools that inject faults).
    """

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.children: dict[str, subprocess.Popen] = {}
        self._specs: dict[str, tuple[list[str], str, bool, Any]] = {}
        self._log_from: dict[str, int] = {}   # where the current run of each child starts in its log
        self._files: list[Any] = []
        self._tees: list[threading.Thread] = []

    def start(self, name: str, args: list[str], python: str, tee_stderr: bool = False,
              stdout=None) -> subprocess.Popen:
        self._specs[name] = (args, python, tee_stderr, stdout)
        path = self.log_dir / f"{name}.log"
        restart = name in self.children
        log = open(path, "a" if restart else "w")
        self._files.append(log)
        self._log_from[name] = log.tell()
        # die_with_parent: a launcher killed hard (SIGKILL) leaves no orphans; run_training blocks
        # until its children are gone, so the creating thread always outlives them
        proc = subprocess.Popen([python, *args], cwd=REPO, env=child_env(), stdin=subprocess.DEVNULL,
                                stdout=stdout if stdout is not None else log,
                                stderr=subprocess.PIPE if tee_stderr else log, text=True,
                                preexec_fn=die_with_parent)
        if tee_stderr:
            tee = threading.Thread(target=_tee, args=(proc.stderr, log), name=f"tee-{name}", daemon=True)
            tee.start()
            self._tees.append(tee)
        self.children[name] = proc
        self._write_pids()
        return proc

    def restart(self, name: str, note: str) -> subprocess.Popen:
        """Start ``name`` again with its command line; ``note`` goes into its log first."""
        self.note(name, note)
        args, python, tee_stderr, stdout = self._specs[name]
        return self.start(name, args, python, tee_stderr, stdout)

    def note(self, name: str, text: str) -> None:
        """A line of the launcher's own in the child's log (``--- text ---``)."""
        try:
            with open(self.log_dir / f"{name}.log", "a") as fh:
                fh.write(f"--- freekick train: {text} ---\n")
        except OSError:
            pass

    def log_tail(self, name: str, n: int = 5) -> str:
        """The last ``n`` lines the child's current run wrote to its log, on one line."""
        path = self.log_dir / f"{name}.log"
        try:
            with open(path, errors="replace") as fh:
                fh.seek(self._log_from.get(name, 0))
                lines = [ln.strip() for ln in fh.read().splitlines() if ln.strip()]
        except OSError:
            lines = []
        if not lines:
            return f"nothing in {path}"
        return f"last lines of {path}: " + " | ".join(lines[-n:])

    def _write_pids(self) -> None:
        tmp = self.log_dir / (PIDS_FILE + ".tmp")
        try:
            tmp.write_text(json.dumps({n: p.pid for n, p in self.children.items()}))
            tmp.replace(self.log_dir / PIDS_FILE)
        except OSError:
            pass

    def stop(self, names: list[str] | None = None, wait_s: float = 5.0) -> None:
        stop_processes([self.children[n] for n in (names or list(self.children)) if n in self.children], wait_s)

    def close(self) -> None:
        self.stop()
        for t in self._tees:
            t.join(timeout=2.0)
        for f in self._files:
            f.close()


def _tee(src, log) -> None:
    """Copy a child's stderr to ours and to its log, line by line, until it closes."""
    try:
        for line in src:
            sys.stderr.write(line)
            sys.stderr.flush()
            try:
                log.write(line)
                log.flush()
            except (OSError, ValueError):   # the log was closed under us: the run is over
                pass
    except (OSError, ValueError):
        pass


def child_pids(out: Path) -> dict[str, int]:
    """The pids of the running ``freekick train`` in ``out`` (DIR/logs/pids.json; {} if none)."""
    try:
        data = json.loads((Path(out) / "logs" / PIDS_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return {str(k): int(v) for k, v in data.items()} if isinstance(data, dict) else {}


@dataclass
class PlayerRestarts:
    """The launcher's restart policy for the four players, and what it did (``counts``)."""

    max_restarts: int = MAX_RESTARTS
    backoff_s: tuple[float, ...] = BACKOFF_S
    counts: dict[str, int] = field(default_factory=dict)
    due: dict[str, float] = field(default_factory=dict)         # role -> when to start it again
    exited_0: dict[str, float] = field(default_factory=dict)    # role -> when it exited 0

    def check(self, sup: Supervisor, trainer: subprocess.Popen, now: float) -> None:
        """Restart what is due; schedule a restart for a player that died or exited early; raise
        LaunchError (naming the signal, with the player's last log lines) when its tries are used up."""
        for name in PLAYERS:
            if name in self.due:
                if now >= self.due[name]:
                    del self.due[name]
                    sup.restart(name, f"restart {self.counts[name]} of {self.max_restarts}")
                continue
            rc = sup.children[name].poll()
            if rc is None:
                continue
            if rc == 0:
                since = self.exited_0.setdefault(name, now)
                if now - since < EARLY_EXIT_GRACE_S or trainer.poll() is not None:
                    continue   # the run may be ending: the players leave on the trainer's stop
            self.exited_0.pop(name, None)
            what = f"{name} {describe_exit(rc)}" + (" before the trainer was done" if rc == 0 else "")
            n = self.counts.get(name, 0)
            if n >= self.max_restarts:
                used = f"no restart left ({n} of --max-restarts {self.max_restarts} used)"
                raise LaunchError(f"{what}; {used}: {sup.log_tail(name)}")
            delay = self.backoff_s[min(n, len(self.backoff_s) - 1)]
            self.counts[name] = n + 1
            self.due[name] = now + delay
            sup.note(name, f"{what}; restarting it in {delay:g} s")
            print(f"freekick train: {what}; restarting it in {delay:g} s (restart {n + 1} of {self.max_restarts}; "
                  f"{sup.log_tail(name, 3)})", file=sys.stderr, flush=True)


def _wait_ready(proc: subprocess.Popen, timeout: float) -> None:
    """Wait for a router's READY line on its stdout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("READY"):
            return
        if not line and proc.poll() is not None:
            raise LaunchError(f"the router exited with code {proc.returncode} before it was ready")
    raise LaunchError(f"the router was not ready within {timeout:g} s")


def _fresh(out: Path) -> None:
    for name in ("episodes.csv", "summary.json", "state_kicker.jsonl", "state_receiver.jsonl"):
        try:
            (out / name).unlink()
        except FileNotFoundError:
            pass


def commands(cfg: TrainingConfig, endpoint: str, trainer_endpoint: str | None = None,
             auth: CredentialStore | None = None, tls: TlsStore | None = None) -> dict[str, list[str]]:
    """The command line of every process of the run (without the interpreter): each gets its part
    of ``cfg.run`` as the flags its parser reads back into a RunConfig, its bus flags and, on a
    secured bus, the paths of its own credentials (usrpwd ``auth`` or the mutual-TLS bundles ``tls``)."""
    run, out, play = cfg.resolved_run_id(), Path(cfg.out), cfg.run
    hosts = cfg.connect is None and cfg.topology != "router"   # the server accepts the others' connections
    ll = ["--lowlatency"] if cfg.use_lowlatency() else []
    trainer_bus = learner_bus = None
    if cfg.connect is not None or cfg.topology == "router":
        server_bus = ["--connect", endpoint]
        bus = ["--connect", endpoint]
    elif cfg.topology == "peer":
        # peers do not route for each other: the learners' reports need a direct link to the trainer
        server_bus = ["--mode", "peer", "--listen", endpoint]
        bus = ["--mode", "peer", "--connect", endpoint]
        trainer_ep = trainer_endpoint or f"{endpoint.split('/', 1)[0]}/127.0.0.1:{free_tcp_port()}"
        trainer_bus = [*bus, "--listen", trainer_ep]
        learner_bus = [*bus, "--connect", trainer_ep]
    else:
        server_bus = ["--mode", "router", "--listen", endpoint, *(["--connect", cfg.uplink] if cfg.uplink else [])]
        bus = ["--connect", endpoint]
    trainer_bus = (trainer_bus or bus) + ll
    learner_bus = (learner_bus or bus) + ll
    server_bus, bus = server_bus + ll, bus + ll
    if cfg.bus_config:
        base = ["--bus-config", str(cfg.bus_config)]
        server_bus, bus = server_bus + base, bus + base
        trainer_bus, learner_bus = trainer_bus + base, learner_bus + base
    if auth is not None:
        # the embedded server presents a user only on its uplink (a secured study router knows it)
        server_bus += auth.flags(run, ("uplink" if auth.has(run, "uplink") else None) if hosts else "server",
                                 serve=hosts)
        trainer_bus += auth.flags(run, "trainer", serve=cfg.topology == "peer" and cfg.connect is None)
    pauth = {pid: auth.flags(run, pid) if auth is not None else [] for pid in ("l1", "l2", "r1", "r2")}
    if tls is not None:   # the embedded server is the router: it takes the router's bundle
        server_bus += tls_flags(tls, run, None if cfg.topology == "embedded" else "server")
        trainer_bus += tls_flags(tls, run, "trainer")
        pauth = {pid: tls_flags(tls, run, pid) for pid in pauth}
    games = play_games(cfg)
    server = ["-m", "sim_server", "--run", run, *server_bus, "--synch", "--seed", str(play.seed * 1000 + play.trial),
              *games["server"],
              "--param", "half_time=-1", "--wait-for", "trainer,l1,l2,r1,r2", "--require-token",
              # a run replays from its seed only when no cycle times out: wait long for a starved
              # process (one that stays silent is dropped after SILENT_AFTER cycles, and a dead
              # one at once, by its liveliness token)
              "--param", f"synch_timeout_ms={SYNCH_TIMEOUT_MS}", *play.flags("fullstate"), *cfg.server_args]
    learn = play.flags("experiment", "seed", "trial", "frozen")
    modules = OPPONENT_MODULES[play.opponents]
    if play.opponents == "planner":   # the older opponents at their strength, and the receiver's old shot
        defender_own = ["--strength", str(play.defender_strength)]
        goalie_own = ["--strength", str(play.goalie_strength)]
        receiver_own = ["--shot", "farthest"]
    else:   # the trilearn opponents draw (their catch) from the run's seed; their knobs are their flags
        seeded = play.flags("seed", "trial")
        defender_own, goalie_own, receiver_own = [*seeded, *play.defender_args], [*seeded, *play.goalie_args], []
    cmds = {
        "server": server,
        "trainer": ["-m", "services.trainer", "--run", run, *trainer_bus,
                    *play.flags("experiment", "episodes", "trial", "seed"),
                    "--out", str(out), "--setup-cycles", str(cfg.setup_cycles), "--progress", str(cfg.progress),
                    *(["--start-episode", str(cfg.start_episode)] if cfg.start_episode is not None else []),
                    *games["trainer"]],
        "kicker": ["-m", "services.players.kicker", "--run", run, *learner_bus, *pauth["l1"],
                   "--side", "l", "--unum", "1", *learn, *games["kicker"]],
        "receiver": ["-m", "services.players.receiver", "--run", run, *learner_bus, *pauth["l2"],
                     "--side", "l", "--unum", "2", *learn, *games["receiver"], *receiver_own],
        "defender": ["-m", modules["defender"], "--run", run, *bus, *pauth["r2"], "--side", "r", "--unum", "2",
                     *defender_own, *games["defender"]],
        "goalie": ["-m", modules["goalie"], "--run", run, *bus, *pauth["r1"], "--side", "r", "--unum", "1",
                   *goalie_own, *games["goalie"]],
    }
    return cmds


def play_games(cfg: TrainingConfig) -> dict[str, list[str]]:
    """Each process's flags of what it plays besides the run's: the learners' state files, and with
    ``--games`` the game count and each game's server seed, output directory, run id and state files."""
    dirs = cfg.game_dirs()
    if cfg.games is None:
        return {"server": [], "trainer": [], "defender": [], "goalie": [],
                "kicker": ["--state", str(dirs[0] / "state_kicker.jsonl")],
                "receiver": ["--state", str(dirs[0] / "state_receiver.jsonl")]}
    seeds = ",".join(str(r.seed * 1000 + r.trial) for r in cfg.game_runs())   # the launcher's one-game rule
    n = ["--games", str(cfg.games)]
    # each game's experiment, trial and seed, to every process that plays them (not the planner opponents)
    specs = game_run_flags(cfg.game_runs()) if cfg.game_specs else []
    opponents = [*n, *specs] if cfg.run.opponents == "trilearn" else n
    return {"server": [*n, "--game-seeds", seeds],
            "trainer": [*n, *specs, *(a for d in dirs for a in ("--game-out", str(d))),
                        *(a for label in cfg.game_labels() for a in ("--game-run-id", label))],
            "kicker": [*n, *specs, *(a for d in dirs for a in ("--game-state", str(d / "state_kicker.jsonl")))],
            "receiver": [*n, *specs, *(a for d in dirs for a in ("--game-state", str(d / "state_receiver.jsonl")))],
            "defender": opponents, "goalie": opponents}


def tls_flags(tls: TlsStore, run: str, role: str | None) -> list[str]:
    """``--tls-dir`` of ``run``'s ``role`` in ``tls``; None: the router's bundle."""
    return ["--tls-dir", str(tls.router_dir if role is None else tls.tls_dir(run, role))]


def run_certificates(cfg: TrainingConfig) -> TlsStore | None:
    """With ``cfg.tls``: fresh certificates for the run's roles and an observer in out/tls."""
    if not cfg.tls:
        return None
    try:
        return TlsStore.create(Path(cfg.out) / "tls", {cfg.resolved_run_id(): (*RUN_ROLES, OBSERVER)})
    except AuthError as exc:
        raise LaunchError(str(exc)) from None


def run_credentials(cfg: TrainingConfig) -> CredentialStore | None:
    """The run's credential store (common.auth): ``auth_dir``, else fresh ones in out/auth when the run
    hosts its bus; None for ``insecure_bus`` or ``--connect`` without ``auth_dir``."""
    try:
        if cfg.insecure_bus or cfg.tls:
            return None
        if cfg.auth_dir is not None:
            store = CredentialStore(cfg.auth_dir)
            for role in RUN_ROLES:
                store.auth_file(cfg.resolved_run_id(), role)
            return store
        if cfg.connect is not None:
            return None
        # the run's roles, and an observer (a viewer may watch; it can send nothing)
        return CredentialStore.create(Path(cfg.out) / "auth", {cfg.resolved_run_id(): (*RUN_ROLES, OBSERVER)})
    except AuthError as exc:
        raise LaunchError(str(exc)) from None


def run_training(cfg: TrainingConfig) -> Path:
    """Run one training run to its end; returns the output directory (episodes.csv, summary.json).

    Raises LaunchError (one line) when a process fails or the run is interrupted; the episode log
    written so far stays.
    """
    affinity = available_cpus()
    if cfg.cpu is not None:
        pin_to_cpu(cfg.cpu)   # the children inherit it; this process gets its own CPUs back at the end
    try:
        return _run_training(cfg)
    finally:
        if cfg.cpu is not None:
            try:
                os.sched_setaffinity(0, affinity)
            except (AttributeError, OSError):
                pass


def _run_training(cfg: TrainingConfig) -> Path:
    out = Path(cfg.out)
    try:
        lock = outlock.hold(out, ".train.lock", "freekick train")   # one run per --out
    except UsageError as exc:
        raise LaunchError(str(exc)) from None
    try:
        return _run_locked(cfg, out)
    finally:
        lock.release()


def _run_locked(cfg: TrainingConfig, out: Path) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
        for d in cfg.game_dirs():
            d.mkdir(parents=True, exist_ok=True)
            if cfg.fresh:
                _fresh(d)
        logs = out / "logs"
        logs.mkdir(exist_ok=True)
    except OSError as exc:
        raise LaunchError(f"cannot use the output directory {out}: {exc.strerror or exc}") from None
    sup = Supervisor(logs)
    restarts = PlayerRestarts(max_restarts=cfg.max_restarts)
    t_launch = time.time()
    stopping = {"signal": None}

    def on_signal(signum, frame):
        stopping["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
        if _main_thread() else {}
    viewer = None   # --view: not one of the run's children (a viewer that fails never stops the run)
    try:
        endpoint = cfg.connect or f"{'tls' if cfg.tls else 'tcp'}/127.0.0.1:{free_tcp_port()}"
        auth = run_credentials(cfg)
        tls = run_certificates(cfg)
        if cfg.connect is None and cfg.topology == "router":
            router = sup.start("router", ["-m", "common.router", "--listen", endpoint,
                                          *(["--lowlatency"] if cfg.use_lowlatency() else []),
                                          *(auth.flags(cfg.resolved_run_id(), None, serve=True) if auth else []),
                                          *(tls_flags(tls, cfg.resolved_run_id(), None) if tls else []),
                                          *(["--bus-config", str(cfg.bus_config)] if cfg.bus_config else [])],
                               cfg.python,
                               stdout=subprocess.PIPE)
            _wait_ready(router, 20.0)
        cmds = commands(cfg, endpoint, auth=auth, tls=tls)
        sup.start("server", cmds["server"], cfg.python)
        for name in ("trainer", *PLAYERS):
            sup.start(name, cmds[name], cfg.python, tee_stderr=(name == "trainer"))
        if cfg.view:   # the browser viewer beside the run (services/viewer/beside.py), stopped with it
            from services.viewer.beside import ViewerError, start_beside
            try:
                run = cfg.resolved_run_id()
                seen = auth.flags(run, OBSERVER) if auth is not None and auth.has(run, OBSERVER) else []
                seen = tls_flags(tls, run, OBSERVER) if tls is not None else seen
                viewer, url = start_beside(run, endpoint, cfg.use_lowlatency(), bus_args=seen)
            except ViewerError as exc:
                raise LaunchError(str(exc)) from None
            print(f"freekick train: watch the run at {url}", file=sys.stderr, flush=True)
        trainer = sup.children["trainer"]
        deadline = None if cfg.timeout is None else time.monotonic() + cfg.timeout
        while trainer.poll() is None:
            if stopping["signal"] is not None:
                raise Interrupted(f"interrupted by signal {stopping['signal']}; the episode log is kept in {out}")
            now = time.monotonic()
            if deadline is not None and now > deadline:
                raise LaunchError(f"the run did not finish within {cfg.timeout:g} s; the episode log is kept in {out}")
            for name in ("router", "server"):   # the bus and the world: not restartable in place
                rc = sup.children[name].poll() if name in sup.children else None
                if rc is not None and trainer.poll() is None:
                    raise LaunchError(f"the {name} {describe_exit(rc)}: the run cannot go on without it (run the "
                                      f"same command again to resume from {out}); {sup.log_tail(name)}")
            restarts.check(sup, trainer, now)
            time.sleep(0.1)
        if trainer.returncode != 0:
            raise LaunchError(f"the trainer {describe_exit(trainer.returncode)} (run the same command again to "
                              f"resume from {out}); {sup.log_tail('trainer')}")
        # the players heard "stop" and leave by themselves; give them a moment, then stop the rest
        end = time.monotonic() + 3.0
        while time.monotonic() < end and any(sup.children[n].poll() is None for n in PLAYERS):
            time.sleep(0.05)
        return out
    finally:
        if viewer is not None:
            stop_processes([viewer])
        sup.close()
        for d in cfg.game_dirs():
            _record_restarts(d / "summary.json", restarts.counts, t_launch)
        for s, h in old.items():
            signal.signal(s, h)


def _record_restarts(path: Path, counts: dict[str, int], since: float) -> None:
    """Add ``restarts`` ({role: n}) to the summary.json the trainer wrote during this run (one from an
    earlier run, or none at all when the trainer was killed, is left alone)."""
    try:
        if path.stat().st_mtime < since:
            return
        summary = json.loads(path.read_text())
        summary["restarts"] = {name: n for name, n in sorted(counts.items()) if n}
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(summary, indent=2))
        tmp.replace(path)
    except (OSError, ValueError, TypeError):
        pass


def _main_thread() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


def parser() -> ArgumentParser:
    p = ArgumentParser(prog="freekick train", description="One training run of the free-kick study.")
    add_run_arguments(p)
    p.add_argument("--out", default="out", help="output directory (episodes.csv, summary.json, logs/)")
    p.add_argument("--run-id", default=None, help="run id (default e<exp>t<trial>s<seed>)")
    p.add_argument("--topology", choices=TOPOLOGIES, default="embedded")
    p.add_argument("--lowlatency", action=argparse.BooleanOptionalAction, default=None,
                   help="zenoh lowlatency transport for every process (default: on when the run hosts its bus, "
                        "off with --connect, where it must match the router)")
    p.add_argument("--connect", default=None, metavar="ENDPOINT", help="use this existing router instead")
    p.add_argument("--uplink", default=None, metavar="ENDPOINT",
                   help="link the run's own (embedded) router to this router: the run is reachable on that bus "
                        "while its per-cycle traffic stays local (how a study runs its trials)")
    p.add_argument("--cpu", type=int, default=None, help="pin every process of the run to this CPU")
    p.add_argument("--start-episode", type=int, default=None, help="resume at this episode")
    p.add_argument("--fresh", action="store_true", help="delete DIR's episode log and learner states first")
    p.add_argument("--setup-cycles", type=int, default=2)
    p.add_argument("--progress", type=int, default=50, help="progress line every N episodes (0: none)")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit of the run in seconds")
    p.add_argument("--max-restarts", type=int, default=MAX_RESTARTS,
                   help=f"restarts per player that dies or exits early (default {MAX_RESTARTS}; 0: none)")
    p.add_argument("--server-arg", action="append", default=[], help="extra argument for the sim server")
    p.add_argument("--view", action="store_true", help="start the browser viewer beside the run, print its URL")
    p.add_argument("--games", type=flag_type("--games", int, check_games), default=None, metavar="N",
                   help="play N games at once in one set of processes (game k: --trial + k, --seed + k; "
                        "output in DIR/game-k)")
    p.add_argument("--game-out", action="append", default=[], metavar="DIR",
                   help="with --games: game k's output directory, once per game (default DIR/game-k)")
    p.add_argument("--game-run-id", action="append", default=[], metavar="R",
                   help="with --games: the run id game k logs, once per game (default: its own run's)")
    add_game_run_argument(p)
    p.add_argument("--auth-dir", default=None, metavar="DIR",
                   help="credential store of the bus (common.auth; default: fresh per-run credentials in "
                        "DIR/auth, none with --connect)")
    p.add_argument("--insecure-bus", action="store_true", default=os.environ.get("FK_INSECURE_BUS") == "1",
                   help="open bus: no credentials, no access control (also FK_INSECURE_BUS=1)")
    p.add_argument("--tls", action="store_true",
                   help="mutual TLS per role instead of passwords: fresh certificates in DIR/tls, the bus on "
                        "tls/ (every topology, not with --connect; docs/deployment.md)")
    p.add_argument("--bus-config", default=os.environ.get("ZENOH_CONFIG"), metavar="FILE",
                   help="zenoh config (JSON5) every process starts from; the project's settings win "
                        "(default $ZENOH_CONFIG)")
    return p


def config_from_args(ns: argparse.Namespace) -> TrainingConfig:
    return TrainingConfig(run=run_config_from_args(ns), out=Path(ns.out), run_id=ns.run_id, connect=ns.connect,
                          topology=ns.topology, uplink=ns.uplink, cpu=ns.cpu, lowlatency=ns.lowlatency,
                          start_episode=ns.start_episode, setup_cycles=ns.setup_cycles, progress=ns.progress,
                          fresh=ns.fresh, timeout=ns.timeout, server_args=tuple(ns.server_arg), view=ns.view,
                          auth_dir=Path(ns.auth_dir) if ns.auth_dir else None, insecure_bus=ns.insecure_bus, tls=ns.tls,
                          bus_config=ns.bus_config, max_restarts=ns.max_restarts, games=ns.games,
                          game_outs=tuple(ns.game_out), game_run_ids=tuple(ns.game_run_id),
                          game_specs=tuple(ns.game_run))


def train_main(argv: list[str] | None = None) -> int:
    def run() -> int:
        cfg = config_from_args(parser().parse_args(argv))
        try:
            run_training(cfg)
        except Interrupted as exc:
            print(f"freekick train: {exc}", file=sys.stderr)
            return 130
        for d in cfg.game_dirs():
            _print_summary(d)
        return 0

    return run_cli("freekick train", run, errors=(LaunchError,))


def _print_summary(out: Path) -> None:
    try:
        s = json.loads((out / "summary.json").read_text())
        print(f"freekick train: {s['episodes']} episodes, pass {s['pass_rate']:.1%}, score {s['score_rate']:.1%}, "
              f"{s['episodes_per_s']:.1f} episodes/s, {s['cycles_per_s']:.0f} cycles/s -> {out}", file=sys.stderr)
    except (OSError, ValueError, KeyError):
        pass


def main(argv: list[str] | None = None) -> int:
    """``freekick`` entry point when services.cli is not installed: delegate to it."""
    from services.cli import main as cli_main
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(train_main())
