"""The processes an env runs on: the sim server (hosting the embedded router unless the env is
given a router to use), the trainer and the built-in players of the agents the env does not
control, started with the launcher's own command lines (services.study.launcher.commands) under
its :class:`~services.study.launcher.Supervisor` (SIGTERM, a bounded wait, SIGKILL; every child dies
with the env's process, services.study.launcher / common.runtime.die_with_parent).

What differs from ``freekick train``: the server waits up to ``idle_timeout`` for a cycle's cmds
(the env's user decides when the next step comes), and the trainer writes its rows without
waiting for the learners' reports and says the judge's HFO-style reason with every end.
"""

from __future__ import annotations

import itertools
import os
import secrets
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from common.bus import free_tcp_port
from services.run_config import RunConfig
from services.study.launcher import LaunchError, Supervisor, TrainingConfig, commands

#: the launcher's process name of each player id
PROCESS_OF = {"l1": "kicker", "l2": "receiver", "r1": "goalie", "r2": "defender"}
TRAINER_FLAGS = ("--no-report-wait", "--end-reason")
_COUNTER = itertools.count()


def new_run_id() -> str:
    """A run id no other env (of this or another process or machine) uses: env-<pid>-<n>-<random>."""
    return f"env-{os.getpid()}-{next(_COUNTER)}-{secrets.token_hex(3)}"


@dataclass(frozen=True)
class ProcessSet:
    """One started set of processes: the run id, the endpoint to connect to, and the supervisor."""

    run_id: str
    endpoint: str
    lowlatency: bool
    supervisor: Supervisor
    out: Path
    keep: bool = False    # the output directory (episodes.csv, logs/) stays after close

    def check(self) -> None:
        """LaunchError (one line, with the log's last lines) when a process has exited."""
        for name, proc in self.supervisor.children.items():
            if proc.poll() is not None:
                raise LaunchError(f"the env's {name} process exited with code {proc.returncode}: "
                                  f"{self.supervisor.log_tail(name)}")

    def close(self) -> None:
        self.supervisor.close()
        if not self.keep:
            shutil.rmtree(self.out, ignore_errors=True)


def start(run: RunConfig, players: tuple[str, ...], connect: str | None, idle_timeout_s: float,
          server_args: tuple[str, ...] = (), python: str | None = None, keep_in: Path | None = None) -> ProcessSet:
    """Start the server, the trainer and the built-in players ``players`` (ids) of one env run.

    The trainer's episodes.csv and every process's log go to a temporary directory deleted at
    close, or to ``keep_in/<run id>/`` (kept) when ``keep_in`` is given."""
    run_id = new_run_id()
    if keep_in is None:
        out = Path(tempfile.mkdtemp(prefix="freekick-env-"))
    else:
        out = Path(keep_in) / run_id
        out.mkdir(parents=True)
    extra = ("--param", f"synch_timeout_ms={int(idle_timeout_s * 1000)}", *server_args)
    cfg = TrainingConfig(run=run, out=out, run_id=run_id, connect=connect, progress=0, server_args=extra,
                         **({"python": python} if python else {}))
    endpoint = connect or f"tcp/127.0.0.1:{free_tcp_port()}"
    cmds = commands(cfg, endpoint)
    cmds["trainer"] = [*cmds["trainer"], *TRAINER_FLAGS]
    (out / "logs").mkdir()
    sup = Supervisor(out / "logs")
    try:
        for name in ("server", "trainer", *(PROCESS_OF[p] for p in players)):
            sup.start(name, cmds[name], cfg.python)
    except BaseException:
        sup.close()
        if keep_in is None:
            shutil.rmtree(out, ignore_errors=True)
        raise
    return ProcessSet(cfg.resolved_run_id(), endpoint, cfg.use_lowlatency(), sup, out, keep_in is not None)

