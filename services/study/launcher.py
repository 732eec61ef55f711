"""``freekick train``: one training run, every service its own OS process on loopback.

    freekick train --experiment N --episodes 2000 --trial K --seed S --out DIR
                   [--fullstate] [--topology embedded|router|peer] [--connect E] [--run-id R]
                   [--opponents trilearn|planner] [--defender-arg A]... [--goalie-arg A]...
                   [--defender-strength X] [--goalie-strength X] [--start-episode K0] [--timeout SECONDS]
                   [--uplink E] [--cpu N] [--frozen]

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

``--cpu N`` pins the launcher and every process of the run to CPU N (docs/reproduce.md: a run on
one CPU costs about a quarter less CPU per cycle on a small VM).  Every child gets the lean zenoh
runtime of :data:`common.bus.LEAN_RUNTIME` unless ``ZENOH_RUNTIME`` is set.

The server gets ``--synch --param half_time=-1`` (no half time in a 2000-episode run).  Progress
lines (episodes, pass and score rates of the last 50, cycles/s) come from the trainer on stderr;
the other processes' output goes to DIR/logs/<name>.log.  SIGINT/SIGTERM stops every child cleanly
(SIGTERM, a bounded wait, then SIGKILL); episodes.csv, flushed per episode, survives.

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
import time
from dataclasses import dataclass, field
from pathlib import Path

from common import outlock
from common.auth import OBSERVER, RUN_ROLES, AuthError, CredentialStore
from common.bus import BusError, free_tcp_port, lean_runtime_env, parse_endpoint
from common.keys import check_run_id
from common.runtime import ArgumentParser, UsageError, die_with_parent, run_cli, stop_processes
from services.run_config import (
    ConfigError,
    RunConfig,
    add_run_arguments,
    check_at_least,
    run_config_from_args,
)

TOPOLOGIES = ("embedded", "router", "peer")
REPO = Path(__file__).resolve().parents[2]


SYNCH_TIMEOUT_MS = 10_000   # the server's wait for a cycle's cmds in a training run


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
    bus_config: str | None = None         # a zenoh config file every process starts from (common.bus)
    server_args: tuple[str, ...] = ()
    python: str = sys.executable
    view: bool = False                    # start freekick view beside the run and print its URL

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
        if self.cpu is not None and self.cpu not in available_cpus():
            raise ConfigError(f"--cpu {self.cpu}: this process may run on CPUs {sorted(available_cpus())} only")
        if self.start_episode is not None:
            check_at_least(self.start_episode, "--start-episode", 0)
        check_at_least(self.setup_cycles, "--setup-cycles", 1)
        check_at_least(self.progress, "--progress", 0)

    def resolved_run_id(self) -> str:
        r = self.run
        return self.run_id or f"e{r.experiment}t{r.trial}s{r.seed}"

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


class Supervisor:
    """Starts named child processes and stops them all: SIGTERM, bounded wait, SIGKILL."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.children: dict[str, subprocess.Popen] = {}
        self._files = []

    def start(self, name: str, args: list[str], python: str, inherit_stderr: bool = False,
              stdout=None) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "w")
        self._files.append(log)
        # die_with_parent: a launcher killed hard (SIGKILL) leaves no orphans; run_training blocks
        # until its children are gone, so the creating thread always outlives them
        proc = subprocess.Popen([python, *args], cwd=REPO, env=child_env(), stdin=subprocess.DEVNULL,
                                stdout=stdout if stdout is not None else log,
                                stderr=None if inherit_stderr else log, text=True, preexec_fn=die_with_parent)
        self.children[name] = proc
        return proc

    def log_tail(self, name: str, n: int = 5) -> str:
        try:
            lines = (self.log_dir / f"{name}.log").read_text().strip().splitlines()
        except OSError:
            return ""
        return " | ".join(lines[-n:])

    def stop(self, names: list[str] | None = None, wait_s: float = 5.0) -> None:
        stop_processes([self.children[n] for n in (names or list(self.children)) if n in self.children], wait_s)

    def close(self) -> None:
        self.stop()
        for f in self._files:
            f.close()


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
             auth: CredentialStore | None = None) -> dict[str, list[str]]:
    """The command line of every process of the run (without the interpreter): each gets its part
    of ``cfg.run`` as the flags its parser reads back into a RunConfig, its bus flags and, on a
    secured bus, the paths of its own credentials."""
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
        trainer_ep = trainer_endpoint or f"tcp/127.0.0.1:{free_tcp_port()}"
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
    server = ["-m", "sim_server", "--run", run, *server_bus, "--synch", "--seed", str(play.seed * 1000 + play.trial),
              "--param", "half_time=-1", "--wait-for", "trainer,l1,l2,r1,r2",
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
                    *(["--start-episode", str(cfg.start_episode)] if cfg.start_episode is not None else [])],
        "kicker": ["-m", "services.players.kicker", "--run", run, *learner_bus, *pauth["l1"],
                   "--side", "l", "--unum", "1", *learn,
                   "--state", str(out / "state_kicker.jsonl")],
        "receiver": ["-m", "services.players.receiver", "--run", run, *learner_bus, *pauth["l2"],
                     "--side", "l", "--unum", "2", *learn, "--state", str(out / "state_receiver.jsonl"), *receiver_own],
        "defender": ["-m", modules["defender"], "--run", run, *bus, *pauth["r2"], "--side", "r", "--unum", "2",
                     *defender_own],
        "goalie": ["-m", modules["goalie"], "--run", run, *bus, *pauth["r1"], "--side", "r", "--unum", "1",
                   *goalie_own],
    }
    return cmds


def run_credentials(cfg: TrainingConfig) -> CredentialStore | None:
    """The run's credential store (common.auth): ``auth_dir``, else fresh ones in out/auth when the run
    hosts its bus; None for ``insecure_bus`` or ``--connect`` without ``auth_dir``."""
    try:
        if cfg.insecure_bus:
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
        if cfg.fresh:
            _fresh(out)
        logs = out / "logs"
        logs.mkdir(exist_ok=True)
    except OSError as exc:
        raise LaunchError(f"cannot use the output directory {out}: {exc.strerror or exc}") from None
    sup = Supervisor(logs)
    stopping = {"signal": None}

    def on_signal(signum, frame):
        stopping["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
        if _main_thread() else {}
    viewer = None   # --view: not one of the run's children (a viewer that fails never stops the run)
    try:
        endpoint = cfg.connect or f"tcp/127.0.0.1:{free_tcp_port()}"
        auth = run_credentials(cfg)
        if cfg.connect is None and cfg.topology == "router":
            router = sup.start("router", ["-m", "common.router", "--listen", endpoint,
                                          *(["--lowlatency"] if cfg.use_lowlatency() else []),
                                          *(auth.flags(cfg.resolved_run_id(), None, serve=True) if auth else []),
                                          *(["--bus-config", str(cfg.bus_config)] if cfg.bus_config else [])],
                               cfg.python,
                               stdout=subprocess.PIPE)
            _wait_ready(router, 20.0)
        cmds = commands(cfg, endpoint, auth=auth)
        sup.start("server", cmds["server"], cfg.python)
        for name in ("trainer", "kicker", "receiver", "defender", "goalie"):
            sup.start(name, cmds[name], cfg.python, inherit_stderr=(name == "trainer"))
        if cfg.view:   # the browser viewer beside the run (services/viewer/beside.py), stopped with it
            from services.viewer.beside import ViewerError, start_beside
            try:
                run = cfg.resolved_run_id()
                seen = auth.flags(run, OBSERVER) if auth is not None and auth.has(run, OBSERVER) else []
                viewer, url = start_beside(run, endpoint, cfg.use_lowlatency(), bus_args=seen)
            except ViewerError as exc:
                raise LaunchError(str(exc)) from None
            print(f"freekick train: watch the run at {url}", file=sys.stderr, flush=True)
        trainer = sup.children["trainer"]
        deadline = None if cfg.timeout is None else time.monotonic() + cfg.timeout
        while trainer.poll() is None:
            if stopping["signal"] is not None:
                raise Interrupted(f"interrupted by signal {stopping['signal']}; the episode log is kept in {out}")
            if deadline is not None and time.monotonic() > deadline:
                raise LaunchError(f"the run did not finish within {cfg.timeout:g} s; the episode log is kept in {out}")
            for name, p in sup.children.items():
                if name != "trainer" and p.poll() is not None and p.returncode != 0:
                    raise LaunchError(f"{name} exited with code {p.returncode}: {sup.log_tail(name)}")
            time.sleep(0.1)
        if trainer.returncode != 0:
            raise LaunchError(f"the trainer exited with code {trainer.returncode}")
        # the players heard "stop" and leave by themselves; give them a moment, then stop the rest
        players = ["kicker", "receiver", "defender", "goalie"]
        end = time.monotonic() + 3.0
        while time.monotonic() < end and any(sup.children[n].poll() is None for n in players):
            time.sleep(0.05)
        return out
    finally:
        if viewer is not None:
            stop_processes([viewer])
        sup.close()
        for s, h in old.items():
            signal.signal(s, h)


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
    p.add_argument("--server-arg", action="append", default=[], help="extra argument for the sim server")
    p.add_argument("--view", action="store_true", help="start the browser viewer beside the run, print its URL")
    p.add_argument("--auth-dir", default=None, metavar="DIR",
                   help="credential store of the bus (common.auth; default: fresh per-run credentials in "
                        "DIR/auth, none with --connect)")
    p.add_argument("--insecure-bus", action="store_true", default=os.environ.get("FK_INSECURE_BUS") == "1",
                   help="open bus: no credentials, no access control (also FK_INSECURE_BUS=1)")
    p.add_argument("--bus-config", default=os.environ.get("ZENOH_CONFIG"), metavar="FILE",
                   help="zenoh config (JSON5) every process starts from; the project's settings win "
                        "(default $ZENOH_CONFIG)")
    return p


def config_from_args(ns: argparse.Namespace) -> TrainingConfig:
    return TrainingConfig(run=run_config_from_args(ns), out=Path(ns.out), run_id=ns.run_id, connect=ns.connect,
                          topology=ns.topology, uplink=ns.uplink, cpu=ns.cpu, lowlatency=ns.lowlatency,
                          start_episode=ns.start_episode, setup_cycles=ns.setup_cycles, progress=ns.progress,
                          fresh=ns.fresh, timeout=ns.timeout, server_args=tuple(ns.server_arg), view=ns.view,
                          auth_dir=Path(ns.auth_dir) if ns.auth_dir else None, insecure_bus=ns.insecure_bus,
                          bus_config=ns.bus_config)


def train_main(argv: list[str] | None = None) -> int:
    def run() -> int:
        cfg = config_from_args(parser().parse_args(argv))
        try:
            out = run_training(cfg)
        except Interrupted as exc:
            print(f"freekick train: {exc}", file=sys.stderr)
            return 130
        _print_summary(out)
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
