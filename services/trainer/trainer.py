"""The trainer (offline coach): places everything each episode, starts the free kick, judges the
episode and tells the learners the outcome and the reward; logs one CSV row per episode.

    python -m services.trainer --run R --connect E --experiment N --episodes K --trial T --seed S --out DIR
           [--start-episode K0] [--setup-cycles 2] [--max-cycles 50] [--join-wait 60] [--progress 50]

Episode n, cycle by cycle (the trainer answers every look with one trainer cmd):

* look t: ``move`` ball and the four players (services.trainer.episode.sample_placement with a generator
  seeded by (seed, trial, n), so a resumed run places exactly the same), ``recover``,
  ``change_mode free_kick_l``, ``say {"ev": "setup", "ep": n, "exp": N, "trial": T}``;
* look t + 1: the same moves again (the players' commands of the cycle the last episode ended
  in were sent before they knew, and the server applies them after the trainer's: a stale dash or
  turn would otherwise spoil the placement);
* look t + setup_cycles: ``change_mode free_kick_l``, ``say {"ev": "go", "ep": n}``;
* from the next look on, every look goes to services.trainer.episode.EpisodeJudge; on its verdict
  ``say {"ev": "end", "ep": n, "outcome", "pass", "shot", "reward"}`` and, in the same cmd, the
  setup of episode n + 1 (the players hear both says in order in one sense).

The learners answer each end with their logging-only report (key ``fk/{run}/player/{id}/report``,
``{"ep", "cell", "weights"}``); the row of episode n is written (and flushed) once both reports are
in; a report that has not come ``REPORT_WAIT`` cycles (and ``REPORT_WAIT_S`` seconds) later never
will (lost with a link, or the learner ignored that end), and the episode is played again instead
(a row has empty learner fields only for players that never report, such as scripted ones; with
``--no-report-wait``, which services.rl's env uses, a row is written at once: its agents need not
report).  ``--end-reason`` adds the judge's HFO-style reason ``"end"`` to the end say (the env's
infos).  At the end the trainer
says ``{"ev": "stop"}``, writes DIR/summary.json and exits 0.

A lost server (its liveliness token ``fk/{run}/alive/server`` vanished, services.players.process.ServerWatch):
the trainer waits up to ``--server-wait`` seconds, joins again when it is back, aborts the episode in
flight (reason ``server lost``) and sets it up again: a new server starts at cycle 0 with a fresh world.
Stopped before the end, the trainer logs no row that still waits for a report (the resumed run plays
that episode again).

Batched (``--games N``, docs/protocol-extensions.md): the process is the trainer of the N games of
a batched server, one :class:`Trainer` per game (its own judge, placements, episode log and summary):
game k plays trial ``--trial`` + k with seed ``--seed`` + k (or the k-th ``--game-run E:T:S``:
services.run_config.game_runs), writes to the k-th ``--game-out`` (default
DIR/game-k) and logs the k-th ``--game-run-id`` (default ``--run``) as its run.  One batch look per
cycle is answered with one batch cmd (:class:`BatchTrainerLink`); it exits once every game is done.

Resume: with ``--start-episode K0`` the run starts at episode K0 and rows >= K0 already in
DIR/episodes.csv are dropped; without it an existing episodes.csv of the same experiment and trial
makes the run continue after its last row.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import sys
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from common import outlock
from common.batch import decode_batch_of, encode_batch, unpack_many
from common.bus import bus_config_from_args, close_quietly, declare_token, open_session, undeclare_all
from common.cmd_token import CmdPublisher
from common.keys import id_from_batch_key, id_from_key
from common.protocol import PROTOCOL_VERSION, InitRequest, Look, TrainerCmd, decode, encode, unpack_map
from common.runtime import UsageError, print_error, run_cli, setup_logging, stop_event
from common.seeding import rng_from
from services.learning import get_experiment
from services.players.process import ServerGone, ServerWatch, base_parser, check_run, join
from services.run_config import (
    RunConfig,
    add_game_run_argument,
    add_run_arguments,
    check_at_least,
    check_games,
    flag_type,
    game_runs,
    run_config_from_args,
)
from services.trainer.episode import EpisodeJudge, sample_placement

log = logging.getLogger("services.trainer")

COLUMNS = ["experiment", "trial", "episode", "kicker_cell", "receiver_cell", "outcome", "pass", "shot", "reward",
           "cycles", "wk1", "wk2", "wk3", "wk4", "wk5", "wr1", "wr2", "wr3", "wr4", "wr5",
           "end", "direct", "by", "pass_cycle", "start_cycle", "seed", "run",
           "kicker_max_pi", "kicker_entropy", "receiver_max_pi", "receiver_entropy"]
PLAYERS = ("l1", "l2", "r1", "r2")
KICKER, RECEIVER = "l1", "l2"
REPORT_WAIT = 20   # cycles a row waits for the learners' reports ...
REPORT_WAIT_S = 10.0   # ... and at least this many seconds (a loaded machine may delay a report)
_REPORT_FIELDS = tuple((pid, cellcol, tuple(f"{prefix}{j + 1}" for j in range(5)), role)
                       for pid, prefix, cellcol, role in ((KICKER, "wk", "kicker_cell", "kicker"),
                                                          (RECEIVER, "wr", "receiver_cell", "receiver")))


def episode_rng(seed: int, trial: int, episode: int) -> np.random.Generator:
    return rng_from(seed, trial, episode, 7)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


class EpisodeLog:
    """DIR/episodes.csv: one row per episode, flushed at once (survives a crash of any process)."""

    def __init__(self, path: Path, experiment: int, trial: int, start_episode: int | None):
        self.path = path
        self._lock = outlock.hold(path.parent, ".episodes.lock", "the trainer writing episodes.csv")
        try:
            self._open(path, experiment, trial, start_episode)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, path: Path, experiment: int, trial: int, start_episode: int | None) -> None:
        rows = self.read(path) if path.exists() else []
        is_mine = [r.get("experiment") == str(experiment) and r.get("trial") == str(trial) for r in rows]
        keep = [r for r, m in zip(rows, is_mine, strict=True) if not m]
        mine = [r for r, m in zip(rows, is_mine, strict=True) if m]
        if start_episode is None:
            done = [int(r["episode"]) for r in mine if r.get("episode", "").isdigit()]
            start_episode = max(done) + 1 if done else 0
        mine = [r for r in mine if r.get("episode", "").isdigit() and int(r["episode"]) < start_episode]
        self.start_episode = start_episode
        self.previous = mine
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        with open(tmp, "w", newline="") as f:      # rewrite without duplicates (atomically), then append
            w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            for r in keep + mine:
                w.writerow(r)
        os.replace(tmp, path)
        self._f = open(path, "a", newline="")
        self._w = csv.writer(self._f)   # the rows in COLUMNS order, as DictWriter(extrasaction="ignore")

    @staticmethod
    def read(path: Path) -> list[dict[str, str]]:
        """The log's complete rows: a torn last line (a crash mid-write: no newline at its end, or
        fewer fields than the header) is dropped, never kept as an episode."""
        with open(path, newline="") as f:
            text = f.read()
        if text and not text.endswith("\n"):
            cut = text.rfind("\n") + 1
            log.warning("%s: dropped a torn last line %r", path, text[cut:][:80])
            text = text[:cut]
        reader = csv.DictReader(text.splitlines())
        rows = []
        for r in reader:
            if None in r or any(v is None for v in r.values()):   # too many or too few fields
                log.warning("%s: dropped a malformed row at line %d", path, reader.line_num)
                continue
            rows.append(r)
        return rows

    def write(self, row: dict) -> None:
        self._w.writerow([_fmt(row.get(k)) for k in COLUMNS])   # a missing column: "" (DictWriter's restval)
        self._f.flush()

    def close(self) -> None:
        self._f.close()
        self._lock.release()


@dataclass(frozen=True)
class TrainerConfig:
    """The trainer's part of a run: what is played (``run``: experiment, episodes, trial, seed) and
    the trainer's own pacing and output.  Validated on construction (ConfigError, one line)."""

    run: RunConfig = field(default_factory=RunConfig)
    out: Path = Path("out")
    run_id: str = "run"
    start_episode: int | None = None
    setup_cycles: int = 2
    max_cycles: int = 50
    join_wait: float = 60.0
    progress: int = 50
    placements: list[dict] | None = None   # scripted situations instead of sample_placement
    wait_reports: bool = True   # False (--no-report-wait): a row is written at once, without the reports
    end_reason: bool = False    # True (--end-reason): the end say also carries the HFO-style "end" reason

    def __post_init__(self) -> None:
        if self.start_episode is not None:
            check_at_least(self.start_episode, "--start-episode", 0)
        check_at_least(self.setup_cycles, "--setup-cycles", 1)
        check_at_least(self.max_cycles, "--max-cycles", 1)
        check_at_least(self.progress, "--progress", 0)


def fixed_moves(p: dict) -> list[list]:
    """Trainer moves for one scripted placement ``{"ball": [x, y], "l1": [x, y, body?], ...}``."""
    bx, by = p["ball"][:2]
    cmds: list[list] = [["move", "ball", float(bx), float(by), 0.0, 0.0, 0.0]]
    for pid in PLAYERS:
        x, y, *rest = p[pid]
        body = float(rest[0]) if rest else math.degrees(math.atan2(by - y, bx - x))
        cmds.append(["move", pid, float(x), float(y), body])
    return cmds


def load_placements(path: str) -> list[dict]:
    """Read a JSON list of scripted placements; UsageError naming the problem."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"cannot read --placements {path}: {exc}") from None
    if not isinstance(data, list) or not data:
        raise UsageError(f"--placements {path}: expected a non-empty JSON list of placements")
    for i, p in enumerate(data):
        try:
            fixed_moves(p)
        except (KeyError, TypeError, ValueError):
            raise UsageError(f"--placements {path}: entry {i} needs ball, l1, l2, r1, r2 as [x, y] pairs") from None
    return data


class Trainer:
    """The trainer's logic without the bus: ``on_look(look) -> list of trainer commands``.

    Reports from the learners arrive through :meth:`on_report` (any thread).
    """

    WAIT, SETUP, PLAY, STOPPING, DONE = "wait", "setup", "play", "stopping", "done"

    def __init__(self, cfg: TrainerConfig):
        self.cfg = cfg
        self.exp = get_experiment(cfg.run.experiment).number
        self.log = EpisodeLog(Path(cfg.out) / "episodes.csv", self.exp, cfg.run.trial, cfg.start_episode)
        self.episode = self.log.start_episode
        self.state = self.WAIT
        self.state_cycle = 0
        self.judge: EpisodeJudge | None = None
        self.pending: list[dict] = []       # rows waiting for reports
        self.reports: dict[int, dict[str, dict]] = {}
        self.lock = threading.Lock()
        self.recent: deque[tuple[int, int]] = deque(maxlen=50)
        self.outcomes: Counter[str] = Counter()
        self.done_episodes = 0
        self.passes = self.goals = 0
        self.t_start = time.monotonic()
        self.first_cycle: int | None = None
        self.last_cycle = 0
        self.placement = None
        self.first_block: list[tuple[int, int]] = []
        #: episodes given up (a participant or cycles lost mid-episode), by reason; each is set up
        #: again with the same seed, so it never reaches the log as an outcome
        self.aborted: Counter[str] = Counter()
        self.replayed = 0
        self._abort_pending = False
        self.wait_since = time.monotonic()   # when the trainer began waiting for the four players
        #: the server's liveliness token vanished (set from zenoh's thread by server_lost): the next
        #: look comes from a server that is back, or a new one that starts afresh at cycle 0
        self._server_lost = False
        self.server_losses = 0
        #: learners that left since the last replay: a report they still owe will never come
        self._lost_learners: set[str] = set()
        self._report_lost = False   # a row gave up waiting for a report: abort the episode in flight
        self._reporters: set[str] = set()   # learners that have reported in this session
        self._cycles_before = 0   # cycles seen from servers before the current one
        self.last_look_at = time.monotonic()
        #: players whose liveliness token vanished (the server's "left" event) and who have not
        #: joined again since: their bodies stay on the field, but nobody plays them
        self.gone: set[str] = set()
        for r in self.log.previous:   # resumed: count what is already done
            self._count(r.get("outcome", ""), int(r.get("pass") or 0), int(r.get("shot") or 0), resumed=True)

    # ---------------------------------------------------------------- bookkeeping
    def _count(self, outcome: str, passed: int, shot: int, resumed: bool = False) -> None:
        self.outcomes[outcome] += 1
        self.recent.append((passed, shot))
        if len(self.first_block) < 50:
            self.first_block.append((passed, shot))
        self.passes += passed
        self.goals += shot
        if not resumed:
            self.done_episodes += 1

    def _uncount(self, row: dict) -> None:
        """Take back the _count of a row that is not logged after all (the latest counted one)."""
        if sum(self.outcomes.values()) <= len(self.first_block):
            self.first_block.pop()
        self.outcomes[row["outcome"]] -= 1
        self.outcomes = +self.outcomes
        if self.recent:
            self.recent.pop()
        self.passes -= row["pass"]
        self.goals -= row["shot"]
        self.done_episodes -= 1

    def on_report(self, pid: str, msg: dict) -> None:
        ep = msg.get("ep")
        if pid not in (KICKER, RECEIVER) or not isinstance(ep, int):
            return
        with self.lock:
            self.reports.setdefault(ep, {})[pid] = msg
            self._reporters.add(pid)

    def _flushable(self, cycle: int) -> bool:
        """Whether _flush_rows(cycle) would write a row: only the first waiting row can go first.
        (Reads the reports without the lock: on_report only adds, a report arriving meanwhile
        waits for the next look as it would behind the lock.)"""
        row = self.pending[0]
        reps = self.reports.get(row["episode"])
        if (reps is not None and len(reps) == 2) or not self.cfg.wait_reports:
            return True
        if self._owed(row):
            return False
        return cycle - row["_at"] >= REPORT_WAIT and time.monotonic() - row["_t"] >= REPORT_WAIT_S

    def _owe(self, row: dict) -> bool:
        """The reports ``row`` still waits for will not come: its episode is to be played again, if
        one of them is a learner's that has reported before (True)."""
        reps = self.reports.get(row["episode"], {})
        missing = {pid for pid in self._reporters if pid not in reps}
        self._lost_learners |= missing
        self._report_lost = self._report_lost or bool(missing)
        return bool(missing)

    def _owed(self, row: dict) -> bool:
        """Whether the row waits for the report of a learner that left (it never comes: the episode
        is played again, :meth:`_rewind_unreported`, never logged with empty fields)."""
        reps = self.reports.get(row["episode"], {})
        return any(pid not in reps for pid in self._lost_learners)

    def _flush_rows(self, cycle: int, force: bool = False) -> None:
        """Write the waiting rows in episode order: a row goes once both reports are in, or after
        REPORT_WAIT cycles *and* REPORT_WAIT_S seconds (a loaded machine may delay a report)."""
        now = None   # the clock is read once, and only when a row has waited REPORT_WAIT cycles
        with self.lock:
            still = []
            for row in self.pending:
                if still:   # a row waits: the later ones wait behind it (episode order)
                    still.append(row)
                    continue
                reps = self.reports.get(row["episode"], {})
                if not force and len(reps) != 2 and self.cfg.wait_reports:
                    if cycle - row["_at"] < REPORT_WAIT or self._owed(row):
                        still.append(row)
                        continue
                    if now is None:
                        now = time.monotonic()
                    if now - row["_t"] < REPORT_WAIT_S:
                        still.append(row)
                        continue
                    # a report that did not come in its time never will (lost with a link, or the
                    # learner ignored that end): the episode is played again, never logged with holes
                    # (players that never report, as scripted ones, get their rows with empty fields)
                    if self._owe(row):
                        still.append(row)
                        continue
                for pid, cellcol, wcols, role in _REPORT_FIELDS:
                    rep = reps.get(pid) or {}
                    ws = rep.get("weights")
                    if not isinstance(ws, list):   # a report is untrusted: weights=5 once raised here
                        ws = []
                    cell = rep.get("cell")
                    row[cellcol] = cell if type(cell) is int and 0 <= cell < 35 else None
                    for key in ("max_pi", "entropy"):   # the policy's concentration (logging only)
                        v = rep.get(key)
                        row[f"{role}_{key}"] = v if isinstance(v, float) and math.isfinite(v) else None
                    for j, col in enumerate(wcols):
                        w = ws[j] if j < len(ws) else None
                        # (a bool is an int to isinstance: a report's False once logged as a weight)
                        row[col] = w if type(w) in (int, float) and math.isfinite(w) else None
                self.reports.pop(row["episode"], None)
                self.log.write(row)
            self.pending = still

    # ---------------------------------------------------------------- episodes
    def _moves(self) -> list[list]:
        if self.cfg.placements:
            return fixed_moves(self.cfg.placements[self.episode % len(self.cfg.placements)])
        return self.placement.moves()

    def _setup_cmds(self, cycle: int) -> list[list]:
        if not self.cfg.placements:
            self.placement = sample_placement(episode_rng(self.cfg.run.seed, self.cfg.run.trial, self.episode))
        moves = self._moves()
        self.state, self.state_cycle = self.SETUP, cycle
        return [*moves, ["recover"], ["change_mode", "free_kick_l"],
                ["say", {"ev": "setup", "ep": self.episode, "exp": self.exp, "trial": self.cfg.run.trial}]]

    def _end(self, result, cycle: int) -> list[list]:
        row = {"experiment": self.exp, "trial": self.cfg.run.trial, "episode": self.episode,
               "outcome": result.outcome, "pass": result.passed, "shot": result.shot, "reward": result.reward,
               "cycles": result.cycles, "end": result.end, "direct": int(result.direct), "by": result.by,
               "pass_cycle": result.pass_cycle, "start_cycle": self.judge.start_cycle, "seed": self.cfg.run.seed,
               "run": self.cfg.run_id, "_at": cycle, "_t": time.monotonic()}
        self.pending.append(row)
        self._count(result.outcome, result.passed, result.shot)
        end = result.end_message(self.episode)
        if self.cfg.end_reason:
            end["end"] = result.end
        cmds = [["say", end]]
        if self.cfg.progress and self.done_episodes % self.cfg.progress == 0:
            self.print_progress()
        self.episode += 1
        if self.episode >= self.cfg.run.episodes:
            self.state, self.state_cycle = self.STOPPING, cycle
            return cmds
        return cmds + self._setup_cmds(cycle)

    def _roster(self, look: Look) -> bool:
        """Follow the server's roster events; True when one of the four players left."""
        left = False
        for e in look.events:
            if e.by in PLAYERS:
                if e.type == "left":
                    self.gone.add(e.by)
                    if e.by in (KICKER, RECEIVER):
                        self._lost_learners.add(e.by)
                    left = True
                elif e.type == "joined":
                    self.gone.discard(e.by)
        return left

    def _lost(self, look: Look, previous: int) -> str | None:
        """Why the episode in flight can no longer be judged, or None: a cycle the trainer never saw
        (an outage, a timeout of its own answer) or a player that left."""
        if look.cycle != previous + 1:
            return "cycles lost"
        if (look.events and self._roster(look)) or not self._all_present(look):
            return "player lost"
        return None

    def _all_present(self, look: Look) -> bool:
        present = {p.id for p in look.players}
        return all(p in present and p not in self.gone for p in PLAYERS)

    def _rewind_unreported(self) -> None:
        """Before the replay: an episode that ended but still waits for the report of a learner that
        left since will never get it (the learner reports before it writes its state file, so its
        new process resumes from the episode before).  That episode, and any after it, is played
        again instead of logged with empty fields (the other learner's update of it is then applied
        twice, as after a crash between an update and the row: docs/services.md, Resume)."""
        lost, self._lost_learners = self._lost_learners, set()
        if not lost or not self.pending:
            return
        with self.lock:
            cut = next((i for i, row in enumerate(self.pending)
                        if any(pid not in self.reports.get(row["episode"], {}) for pid in lost)), None)
            if cut is None:
                return
            dropped, self.pending = self.pending[cut:], self.pending[:cut]
            for row in dropped:
                self.reports.pop(row["episode"], None)
        for row in reversed(dropped):
            self._uncount(row)
        self.episode = dropped[0]["episode"]
        log.warning("episode %d is played again: %s left before reporting it", self.episode,
                    " and ".join(sorted(lost)))

    def _abort(self, reason: str, cycle: int) -> list[list]:
        """Give the episode up and wait to set it up again (same episode number, same seed)."""
        log.warning("episode %d aborted at cycle %d (%s): it will be replayed", self.episode, cycle, reason)
        self.aborted[reason] += 1
        self._abort_pending = True
        self.wait_since = time.monotonic()
        self.state, self.state_cycle, self.judge = self.WAIT, cycle, None
        return [["say", {"ev": "abort", "ep": self.episode}]]

    def server_lost(self) -> None:
        """The server's liveliness token vanished (any thread): the episode in flight is lost."""
        self._server_lost = True

    def _server_back(self, cycle: int, previous: int) -> None:
        """The first look after the server was lost: the same server after a router outage, or a new
        one with a fresh world at cycle 0.  Count the old server's cycles, and let what waits for a
        number of cycles (rows for their reports, the stop) count from this look.  The roster starts
        again too: a new server's looks list only who joined it (a player lost meanwhile is missing)."""
        self._server_lost = False
        self.server_losses += 1
        if self.first_cycle is not None:
            self._cycles_before += max(0, previous - self.first_cycle)
        self.first_cycle = previous = cycle - 1
        self.state_cycle = cycle
        for row in self.pending:   # a report sent while our link was down is lost: play that episode again
            self._owe(row)
        self._report_lost = False   # the caller aborts the episode in flight anyway
        self.gone.clear()

    def on_look(self, look: Look) -> list[list]:
        cycle = look.cycle
        self.last_look_at = time.monotonic()
        previous = self.last_cycle
        if self.first_cycle is None:
            self.first_cycle = previous = cycle - 1
        self.last_cycle = cycle
        if self._server_lost:
            self._server_back(cycle, previous)
            if self.state in (self.PLAY, self.SETUP):
                return self._abort("server lost", cycle)
        if self.pending and self._flushable(cycle):
            self._flush_rows(cycle)
            if self._report_lost:
                self._report_lost = False
                if self.state in (self.PLAY, self.SETUP):
                    return self._abort("report lost", cycle)
        state = self.state
        if state == self.PLAY:   # the common cycle: the judge, and nothing to send until its verdict
            if cycle != previous + 1 or look.events:
                reason = self._lost(look, previous)
                if reason is not None:
                    return self._abort(reason, cycle)
            result = self.judge.feed(look)
            if result is None:
                return []
            if result.cycles > self.cfg.max_cycles:   # never logged: the limit is the limit
                return self._abort("over the cycle limit", cycle)
            return self._end(result, cycle)
        if state == self.WAIT:
            if look.events:
                self._roster(look)
            if not self._all_present(look):
                return []
            if self._abort_pending:
                self._abort_pending = False
                self.replayed += 1
                self._rewind_unreported()
                if self.episode >= self.cfg.run.episodes:
                    self.state, self.state_cycle = self.STOPPING, cycle
                    return []
                return self._setup_cmds(cycle)
            self.t_start, self.first_cycle, self._cycles_before = time.monotonic(), cycle, 0
            if self.episode >= self.cfg.run.episodes:
                self.state, self.state_cycle = self.STOPPING, cycle
                return []
            return self._setup_cmds(cycle)
        if state == self.SETUP:
            reason = self._lost(look, previous)
            if reason is not None:
                return self._abort(reason, cycle)
            if cycle - self.state_cycle < self.cfg.setup_cycles:
                # the players' commands of the cycle the episode ended in (sent before they knew)
                # acted after the placement: place everything again, exactly, once
                return self._moves() if cycle - self.state_cycle == 1 else []
            self.state = self.PLAY
            self.judge = EpisodeJudge(KICKER, RECEIVER, max_cycles=self.cfg.max_cycles)
            return [["change_mode", "free_kick_l"], ["say", {"ev": "go", "ep": self.episode}]]
        if state == self.STOPPING:
            if look.events:
                self._roster(look)
            if self._lost_learners and any(self._owed(r) for r in self.pending):
                # the last episodes wait for a report that never comes: play them again
                self.state, self.wait_since, self._abort_pending = self.WAIT, time.monotonic(), True
                return []
            if self.pending and (cycle - self.state_cycle < REPORT_WAIT
                                 or time.monotonic() - self.pending[-1]["_t"] < REPORT_WAIT_S):
                self._flush_rows(cycle)
                if self.pending:
                    return []
            self._flush_rows(cycle, force=True)
            self.state = self.DONE
            return [["say", {"ev": "stop"}]]
        return []

    # ---------------------------------------------------------------- reporting
    def rates(self, rows) -> tuple[float, float]:
        rows = list(rows)
        if not rows:
            return 0.0, 0.0
        return sum(p for p, _ in rows) / len(rows), sum(s for _, s in rows) / len(rows)

    def cycles(self) -> int:
        """Cycles seen since the run started (over every server it had)."""
        return self._cycles_before + self.last_cycle - (self.first_cycle or 0)

    def cycles_per_s(self) -> float:
        dt = time.monotonic() - self.t_start
        return self.cycles() / dt if dt > 0 else 0.0

    def print_progress(self) -> None:
        p, s = self.rates(self.recent)
        dt = time.monotonic() - self.t_start
        print(f"[{self.cfg.run_id}] episode {self.episode + 1}/{self.cfg.run.episodes}  last {len(self.recent)}: "
              f"pass {p:.0%} score {s:.0%}  {self.done_episodes / dt if dt > 0 else 0:.1f} episodes/s  "
              f"{self.cycles_per_s():.0f} cycles/s", file=sys.stderr, flush=True)

    def summary(self) -> dict:
        dt = time.monotonic() - self.t_start
        total = sum(self.outcomes.values())
        p_first, s_first = self.rates(self.first_block)
        p_last, s_last = self.rates(self.recent)
        return {"run": self.cfg.run_id, "experiment": self.exp, "trial": self.cfg.run.trial, "seed": self.cfg.run.seed,
                "complete": self.state == self.DONE and total >= self.cfg.run.episodes,
                "episodes_planned": self.cfg.run.episodes, "episodes": total, "episodes_this_session": self.done_episodes,
                "start_episode": self.log.start_episode, "pass_rate": self.passes / total if total else 0.0,
                "score_rate": self.goals / total if total else 0.0, "pass_rate_first50": p_first,
                "score_rate_first50": s_first, "pass_rate_last50": p_last, "score_rate_last50": s_last,
                "outcomes": dict(self.outcomes), "aborted": dict(self.aborted), "replayed": self.replayed,
                "server_lost": self.server_losses, "wall_s": dt,
                "cycles": self.cycles(), "cycles_per_s": self.cycles_per_s(),
                "episodes_per_s": self.done_episodes / dt if dt > 0 else 0.0}

    def close(self) -> None:
        # at the end (DONE) every waiting row has had its wait; a run stopped before (a signal, a lost
        # server) logs only the rows whose reports are in: the rest are played again on resume
        self._flush_rows(self.last_cycle, force=self.state == self.DONE)
        if self.pending:
            log.warning("episodes %s not logged: their reports were not in when the run stopped (a resumed run "
                        "plays them again)", ", ".join(str(r["episode"]) for r in self.pending))
            for row in reversed(self.pending):   # nor counted in the summary
                self._uncount(row)
            self.pending = []
        self.log.close()
        out = Path(self.cfg.out) / "summary.json"
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.summary(), indent=2))
        tmp.replace(out)


class TrainerLink:
    """The trainer's bus side: token, look subscriber answering at once, cmd publisher, reports."""

    def __init__(self, session: zenoh.Session, keys, trainer: Trainer, stop: threading.Event):
        self.trainer, self.stop = trainer, stop
        self.malformed = 0
        self.failures = 0
        self.cmd = CmdPublisher(session, keys.trainer_cmd)   # attaches the join token
        self._subs = [session.declare_subscriber(keys.report_all, self._on_report),
                      session.declare_subscriber(keys.look, self._on_look)]
        self._token = declare_token(session, keys.alive_trainer)   # last, as a player's (PlayerLink)

    def _on_report(self, sample: zenoh.Sample) -> None:
        msg = unpack_map(sample.payload.to_bytes())
        pid = id_from_key(str(sample.key_expr))
        if isinstance(msg, dict) and pid is not None:
            self.trainer.on_report(pid, msg)

    def _on_look(self, sample: zenoh.Sample) -> None:
        look = decode(sample.payload.to_bytes(), Look)
        if not look:
            self.malformed += 1
            if self.malformed in (1, 10, 100):
                log.warning("dropped %d malformed looks (%s)", self.malformed, look.reason)
            return
        if self.stop.is_set():
            return
        try:
            cmds = self.trainer.on_look(look)
        except Exception:
            self.failures += 1
            log.exception("trainer failed on cycle %d", look.cycle)
            cmds = []
        try:
            self.cmd.put(encode(TrainerCmd(look.cycle, cmds)))
        except zenoh.ZError:   # the session is closing under an in-flight callback: nothing to answer
            return
        if self.trainer.state == Trainer.DONE:
            self.stop.set()

    def close(self) -> None:
        undeclare_all([*self._subs, self._token, self.cmd])


class BatchTrainerLink:
    """The trainer's bus side in a batched run (``--games``): one batch look subscriber answering every
    game's look with that game's :class:`Trainer` at once, one batch cmd publisher, the games' reports."""

    def __init__(self, session: zenoh.Session, keys, trainers: list[Trainer], stop: threading.Event):
        self.trainers, self.stop = trainers, stop
        self.games = len(trainers)
        self.malformed = 0
        self.failures = 0
        self.cmd = CmdPublisher(session, keys.batch_trainer_cmd)   # attaches the join token, as TrainerLink's
        self._subs = [session.declare_subscriber(keys.batch_report_all, self._on_report),
                      session.declare_subscriber(keys.batch_look, self._on_look)]
        self._token = declare_token(session, keys.alive_trainer)

    def _on_report(self, sample: zenoh.Sample) -> None:
        items = unpack_many(sample.payload.to_bytes(), self.games)   # a learner's reports of one cycle
        pid = id_from_batch_key(str(sample.key_expr))
        if not isinstance(items, list) or pid is None:
            return
        for game, payload in items:
            msg = unpack_map(payload)
            if isinstance(msg, dict):
                self.trainers[game].on_report(pid, msg)

    def _drop(self, reason: str) -> None:
        self.malformed += 1
        if self.malformed in (1, 10, 100):
            log.warning("dropped %d malformed batch looks (%s)", self.malformed, reason)

    def _on_look(self, sample: zenoh.Sample) -> None:
        looks = decode_batch_of(sample.payload.to_bytes(), self.games, Look)
        if not isinstance(looks, list):
            return self._drop(looks.reason)
        if self.stop.is_set():
            return
        out = []
        for k, (trainer, look) in enumerate(zip(self.trainers, looks, strict=True)):
            if look is None:   # the server retired game k (after this trainer's stop)
                out.append(None)
                continue
            try:
                cmds = trainer.on_look(look)
            except Exception:
                self.failures += 1
                log.exception("game %d's trainer failed on cycle %d", k, look.cycle)
                cmds = []
            out.append(TrainerCmd(look.cycle, cmds).to_wire())   # packed below, in one go
        try:
            self.cmd.put(encode_batch(out))
        except zenoh.ZError:
            return
        if all(t.state == Trainer.DONE for t in self.trainers):
            self.stop.set()

    def close(self) -> None:
        undeclare_all([*self._subs, self._token, self.cmd])


def parser():
    p = base_parser("services.trainer", "The trainer (offline coach) of the free-kick study.")
    add_run_arguments(p, "experiment", "episodes", "trial", "seed")
    p.add_argument("--out", default="out", help="directory for episodes.csv and summary.json")
    for flag, default, text in (("--start-episode", None, "resume at this episode (default: after the CSV's last)"),
                                ("--setup-cycles", 2, "cycles between setup and go (default 2)"),
                                ("--max-cycles", 50, "episode length limit in cycles (default 50)"),
                                ("--progress", 50, "print progress every N episodes on stderr (0: never)")):
        p.add_argument(flag, type=flag_type(flag, int), default=default, help=text)
    p.add_argument("--placements", default=None, metavar="FILE",
                   help="JSON list of scripted placements used in turn instead of the paper's random ones")
    p.add_argument("--no-report-wait", dest="wait_reports", action="store_false",
                   help="write each row at once, without waiting for the learners' reports (services.rl's env)")
    p.add_argument("--end-reason", action="store_true",
                   help="the end say also carries the HFO-style reason \"end\" (services.rl's env)")
    p.add_argument("--games", type=flag_type("--games", int, check_games), default=None, metavar="N",
                   help="be the trainer of N games of a batched server (game k: --trial + k, --seed + k)")
    p.add_argument("--game-out", action="append", default=[], metavar="DIR",
                   help="with --games: game k's output directory, once per game (default DIR/game-k)")
    p.add_argument("--game-run-id", action="append", default=[], metavar="R",
                   help="with --games: the run id game k logs, once per game (default --run)")
    add_game_run_argument(p)
    return p


def game_configs(ns) -> list[TrainerConfig]:
    """The TrainerConfig of every game of ``--games`` (UsageError when the per-game lists do not match)."""
    n = ns.games
    for flag, given in (("--game-out", ns.game_out), ("--game-run-id", ns.game_run_id)):
        if given and len(given) != n:
            raise UsageError(f"{flag} must be given once per game ({n}), got {len(given)}")
    outs = [Path(d) for d in ns.game_out] or [Path(ns.out) / f"game-{k}" for k in range(n)]
    labels = ns.game_run_id or [ns.run] * n
    for label in labels:
        try:
            check_run(label)
        except UsageError as exc:
            raise UsageError(f"--game-run-id: {exc}") from None
    if len(set(map(str, outs))) != n:
        raise UsageError("--game-out: every game needs its own directory")
    base = config_from_args(ns)
    runs = game_runs(base.run, n, ns.game_run)
    return [replace(base, run=runs[k], out=outs[k], run_id=labels[k]) for k in range(n)]


def config_from_args(ns) -> TrainerConfig:
    return TrainerConfig(run=run_config_from_args(ns), out=Path(ns.out), run_id=ns.run,
                         start_episode=ns.start_episode, setup_cycles=ns.setup_cycles, max_cycles=ns.max_cycles,
                         join_wait=ns.join_wait, progress=ns.progress, wait_reports=ns.wait_reports,
                         end_reason=ns.end_reason,
                         placements=None if ns.placements is None else load_placements(ns.placements))


def _supervise(trainers: list[Trainer], watch: ServerWatch, session, request: InitRequest, stop: threading.Event,
               join_wait: float) -> str | None:
    """One check of the trainer's main loop: rejoin a server that is back; a one-line reason to give
    up (the server gone for --server-wait, the players not back, no look for --join-wait) or None."""
    try:
        if watch.tend(session, request, stop) is not None:   # back: every bound counts from now
            for trainer in trainers:
                trainer.wait_since = trainer.last_look_at = time.monotonic()
    except ServerGone as exc:
        return f"{exc} (episode {trainers[0].episode} not played)"
    if watch.lost:
        return None
    for k, trainer in enumerate(trainers):
        problem = _bounds(trainer, join_wait)
        if problem is not None:
            return problem if len(trainers) == 1 else f"game {k}: {problem}"
    return None


def _bounds(trainer: Trainer, join_wait: float) -> str | None:
    now = time.monotonic()
    if trainer.state == Trainer.WAIT and now - trainer.wait_since > join_wait:
        what = "come back" if trainer.aborted else "join"
        return f"the four players did not {what} within {join_wait:g} s (episode {trainer.episode} not played)"
    if trainer.state != Trainer.DONE and now - trainer.last_look_at > join_wait:
        return (f"the server sent no look for {join_wait:g} s (it holds until every participant of the run "
                f"has joined; episode {trainer.episode} not played)")
    return None


def main(argv: list[str] | None = None) -> int:
    p = parser()

    def run() -> int:
        ns = p.parse_args(argv)
        keys = check_run(ns.run)
        if ns.games is None:
            if ns.game_out or ns.game_run_id or ns.game_run:
                raise UsageError("--game-out, --game-run-id and --game-run need --games")
            configs = [config_from_args(ns)]
        else:
            configs = game_configs(ns)
        setup_logging("services.trainer", ns.log_level)
        trainers: list[Trainer] = []
        try:
            for cfg in configs:
                trainers.append(Trainer(cfg))
        except OSError as exc:
            for t in trainers:
                t.log.close()
            raise UsageError(f"cannot write the episode log in {cfg.out}: {exc}") from None
        join_wait = configs[0].join_wait
        stop = stop_event()
        session = open_session(bus_config_from_args(ns), wait_s=ns.connect_wait)
        link = watch = None
        rc = 0
        try:
            if ns.games is None:
                link = TrainerLink(session, keys, trainers[0], stop)
            else:
                link = BatchTrainerLink(session, keys, trainers, stop)

            def lost() -> None:
                for t in trainers:
                    t.server_lost()

            watch = ServerWatch(session, keys, "trainer", ns.server_wait, on_lost=lost, cmd=link.cmd)
            request = InitRequest(PROTOCOL_VERSION, "trainer", role="trainer", token=True, games=ns.games)
            join(session, keys, request, join_wait, stop, link.cmd)
            for t in trainers:
                t.wait_since = t.last_look_at = time.monotonic()
            while not stop.wait(0.05):
                problem = _supervise(trainers, watch, session, request, stop, join_wait)
                if problem is not None:
                    print_error("services.trainer", problem)
                    rc = 1
                    break
            if all(t.state == Trainer.DONE for t in trainers):
                time.sleep(0.2)   # let the stop say reach the server before the session goes
        finally:
            if watch is not None:
                watch.close()
            if link is not None:
                link.close()
            close_quietly(session)
            for t in trainers:
                t.close()
        return rc

    return run_cli("services.trainer", run)


if __name__ == "__main__":
    sys.exit(main())
