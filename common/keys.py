"""Every zenoh key expression of PROTOCOL.md, built in one place (``fk/{run}/...``)."""

from __future__ import annotations

import re

RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
PLAYER_ID = re.compile(r"^([lr])([1-9]|1[01])$")


def check_run_id(run: str) -> str:
    """Return ``run`` if it is a valid run id (``[A-Za-z0-9_-]{1,64}``), else raise ValueError."""
    if not isinstance(run, str) or not RUN_ID.match(run):
        raise ValueError(f"bad run id {run!r}: use 1-64 characters of [A-Za-z0-9_-]")
    return run


def player_id(side: str, unum: int) -> str:
    """``("l", 1) -> "l1"``; raises ValueError for a side other than l/r or a unum outside 1..11."""
    pid = f"{side}{unum}"
    if not PLAYER_ID.match(pid):
        raise ValueError(f"bad player: side must be l or r and unum 1..11, got {side!r} {unum!r}")
    return pid


def parse_player_id(pid: str) -> tuple[str, int] | None:
    """``"r2" -> ("r", 2)``; None when ``pid`` is not a player id."""
    m = PLAYER_ID.match(pid) if isinstance(pid, str) else None
    return (m.group(1), int(m.group(2))) if m else None


class Keys:
    """Key expressions of one run.

    >>> k = Keys("demo")
    >>> k.sense("l1")
    'fk/demo/player/l1/sense'
    >>> k.cmd_every
    'fk/demo/**/cmd'
    """

    __slots__ = ("run", "root", "init", "status", "recent", "look", "trainer_cmd", "monitor", "alive_trainer",
                 "alive_server", "alive_all", "cmd_every", "report_all", "batch_look", "batch_trainer_cmd",
                 "batch_report_all")

    def __init__(self, run: str) -> None:
        self.run = check_run_id(run)
        self.root = f"fk/{run}"
        self.init = f"{self.root}/server/init"
        self.status = f"{self.root}/server/status"
        #: extension: the server's recent monitor records, asked for by a viewer (sim_server.recent)
        self.recent = f"{self.root}/server/recent"
        self.look = f"{self.root}/trainer/look"
        self.trainer_cmd = f"{self.root}/trainer/cmd"
        self.monitor = f"{self.root}/monitor"
        self.alive_trainer = f"{self.root}/alive/trainer"
        #: the server's own token: the clients follow it to notice a lost (or restarted) server; it
        #: is no participant (id_from_key ignores it)
        self.alive_server = f"{self.root}/alive/server"
        self.alive_all = f"{self.root}/alive/*"
        #: every participant's cmd, the players' and the trainer's: the server's one cmd subscriber
        self.cmd_every = f"{self.root}/**/cmd"
        #: extension: learners' logging-only reports to the trainer (docs/protocol-extensions.md)
        self.report_all = f"{self.root}/player/*/report"
        #: extension: the batch transport of a server running N games at once (``--games``,
        #: docs/protocol-extensions.md): one message per role and cycle carries every game's
        self.batch_look = f"{self.root}/batch/trainer/look"
        self.batch_trainer_cmd = f"{self.root}/batch/trainer/cmd"
        self.batch_report_all = f"{self.root}/batch/player/*/report"

    def alive(self, pid: str) -> str:
        return f"{self.root}/alive/{pid}"

    def sense(self, pid: str) -> str:
        return f"{self.root}/player/{pid}/sense"

    def cmd(self, pid: str) -> str:
        return f"{self.root}/player/{pid}/cmd"

    def error(self, pid: str) -> str:
        return f"{self.root}/player/{pid}/error"

    def report(self, pid: str) -> str:
        return f"{self.root}/player/{pid}/report"

    def batch_sense(self, pid: str) -> str:
        return f"{self.root}/batch/player/{pid}/sense"

    def batch_cmd(self, pid: str) -> str:
        return f"{self.root}/batch/player/{pid}/cmd"

    def batch_error(self, pid: str) -> str:
        return f"{self.root}/batch/player/{pid}/error"

    def batch_report(self, pid: str) -> str:
        return f"{self.root}/batch/player/{pid}/report"


def id_from_key(key: str) -> str | None:
    """The player id or ``"trainer"`` in a key such as ``fk/R/player/l1/cmd`` or ``fk/R/alive/l1``."""
    parts = str(key).split("/")
    if len(parts) >= 4 and parts[0] == "fk":
        if parts[2] == "player" and len(parts) >= 5:
            return parts[3] if PLAYER_ID.match(parts[3]) else None
        if parts[2] == "alive":
            return parts[3] if parts[3] == "trainer" or PLAYER_ID.match(parts[3]) else None
    return None


def id_from_batch_key(key: str) -> str | None:
    """The player id in a batch key such as ``fk/R/batch/player/l1/cmd``; None otherwise."""
    parts = str(key).split("/")
    if len(parts) >= 6 and parts[0] == "fk" and parts[2] == "batch" and parts[3] == "player":
        return parts[4] if PLAYER_ID.match(parts[4]) else None
    return None
