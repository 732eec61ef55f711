"""The free kick as a PettingZoo ``ParallelEnv`` over the real bus (docs/env.md).

    from services.rl import FreeKickEnv
    env = FreeKickEnv()                       # kicker l1 and receiver l2, cell actions
    obs, infos = env.reset(seed=7)
    obs, rewards, terms, truncs, infos = env.step({"l1": 12, "l2": 12})

The env starts the sim server (hosting the embedded router), the trainer and the built-in
players of the agents it does not control as processes (services.rl.processes, the launcher's
commands), and joins the run as a bus client for each of its agents (services.rl.link).  One
episode is the trainer's: placement, "go", the judge's verdict (docs/services.md).

* ``reset()`` plays the run on to the next episode's "go" and returns the agents' observations of
  that cycle; an episode still in flight is played out first (low level: no commands; cell level:
  the built-in frozen learner's cell when no cell was given).
* ``reset(seed=s)`` starts a fresh process set with seed ``s`` (the server holds at cycle 0 until
  every participant has joined, so the episodes that follow are a function of ``s`` and the
  actions alone); measured cost in docs/env.md.
* ``step(actions)``: cell level, one step is the whole episode (the cells are played by the
  learners' skills, services.rl.agents); low level, one step is one cycle.
* rewards: the paper's episode reward (-30 / 5 / 100) at the end of an episode, 0 before; or
  ``reward_fn(outcome)`` over the judge's :class:`Outcome`.
* terminations / truncations: the judge's verdict ends the episode; at low level the 50-cycle limit
  (``OUT_OF_TIME``) is a truncation, at cell level every verdict is a termination (the one decision
  of the episode has its outcome).  An episode the trainer gives up (a process lost) is truncated
  with ``infos["aborted"]``.
* infos at the end: ``outcome`` (the judge's: ``GOAL``, ``CAPTURED_BY_DEFENSE``, ``OUT_OF_BOUNDS``,
  ``OUT_OF_TIME``, ``OFFSIDE``, or ``SHOT_SAVED``/``SHOT_MISSED`` after a received pass), ``end``
  (HFO's name of the reason, never ``SHOT_*``), ``pass``, ``shot``, ``episode``.  At "go" (cell
  level) ``situation``: what the agent's world model believes (services.learning.Situation), the
  input of the paper's heuristics.
* ``close()`` stops every process (as does the interpreter's exit, and the env's process dying).
"""

from __future__ import annotations

import atexit
import copy
import queue
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pettingzoo import ParallelEnv

from common.bus import BusError
from common.protocol import Look, Sense
from services.rl import processes
from services.rl.agents import CELL_AGENTS, LowAgent
from services.rl.link import EnvBus, EnvError
from services.rl.spaces import (
    ACTION_LEVELS,
    OBSERVATIONS,
    PLAYER_IDS,
    ROLES,
    action_checker,
    fullstate_obs,
    low_cmd,
    make_spaces,
    noop_low_action,
    sense_obs,
)
from services.run_config import DEFAULT_STRENGTH, ConfigError, RunConfig
from services.study.launcher import LaunchError
from sim_server.params import DEFAULTS as PARAM_DEFAULTS
from sim_server.params import ServerParams

RUN_EPISODES = 10**9   # the trainer's episode budget of an env run: never reached
OUT_OF_TIME = "OUT_OF_TIME"


@dataclass(frozen=True)
class Outcome:
    """The judge's verdict on one episode, as the trainer says it (or an abort)."""

    episode: int
    outcome: str | None       # GOAL, CAPTURED_BY_DEFENSE, ..., SHOT_SAVED, SHOT_MISSED; None: aborted
    end: str | None           # HFO's name of the reason (never SHOT_*)
    passed: int = 0
    shot: int = 0
    reward: float = 0.0       # the paper's reward (-30 / 5 / 100); 0 when aborted
    aborted: bool = False

    @classmethod
    def from_event(cls, ev: dict) -> Outcome:
        if ev.get("ev") == "abort":
            return cls(int(ev["ep"]), None, None, aborted=True)
        return cls(int(ev["ep"]), str(ev.get("outcome")), str(ev.get("end", ev.get("outcome"))),
                   int(ev.get("pass") or 0), int(ev.get("shot") or 0), float(ev.get("reward") or 0.0))


@dataclass(frozen=True)
class EnvConfig:
    """What an env plays and where its processes run.  Validated on construction (ConfigError)."""

    agents: tuple[str, ...] = ("l1", "l2")     # controlled; the others are played by the built-in players
    action_level: str = "cells"                # "cells" (l1/l2 only) or "low"
    observation: str = "sense"                 # "sense" or "fullstate"
    experiment: int = 1                        # the built-in learners' experiment (their heuristics)
    seed: int = 0                              # the run of the first reset() without a seed
    trial: int = 0
    defender_strength: float = DEFAULT_STRENGTH["defender"]
    goalie_strength: float = DEFAULT_STRENGTH["goalie"]
    reward_fn: Callable[[Outcome], float] | None = None
    connect: str | None = None                 # a router to run on (default: the server hosts one)
    max_cycles: int = 50                       # the trainer's (and the judge's) episode limit
    step_timeout: float = 60.0                 # seconds a step waits for the next sense
    start_timeout: float = 120.0               # seconds a (re)start waits for the run to take the agents
    idle_timeout: float = 3600.0               # seconds the server waits for the env's next step
    server_params: dict[str, Any] = field(default_factory=dict)   # --param overrides (and the spaces')
    log_dir: str | None = None                 # keep each run's logs/ and episodes.csv in log_dir/<run id>/

    def __post_init__(self) -> None:
        agents = tuple(self.agents)
        object.__setattr__(self, "agents", agents)
        if not agents or len(set(agents)) != len(agents) or not set(agents) <= set(PLAYER_IDS):
            raise ConfigError(f"agents must be distinct ids of {', '.join(PLAYER_IDS)}, got {list(agents)}")
        if self.action_level not in ACTION_LEVELS:
            raise ConfigError(f"action_level must be one of {', '.join(ACTION_LEVELS)}, got {self.action_level!r}")
        if self.observation not in OBSERVATIONS:
            raise ConfigError(f"observation must be one of {', '.join(OBSERVATIONS)}, got {self.observation!r}")
        if self.action_level == "cells" and not set(agents) <= set(CELL_AGENTS):
            raise ConfigError("the cell level is the kicker's and the receiver's (l1, l2): use action_level='low'")
        if self.max_cycles != 50:
            raise ConfigError("max_cycles: the judge's episode limit is 50 cycles")
        for name in ("step_timeout", "start_timeout", "idle_timeout"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")
        self.run(self.seed)   # validates experiment, trial, seed and the strengths
        unknown = sorted(set(self.server_params) - set(PARAM_DEFAULTS))
        if unknown:
            raise ConfigError(f"server_params: unknown server parameters {', '.join(map(str, unknown))}")
        try:
            self.params()
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"server_params: {exc}") from None

    def run(self, seed: int) -> RunConfig:
        return RunConfig(experiment=self.experiment, episodes=RUN_EPISODES, trial=self.trial, seed=seed,
                         defender_strength=self.defender_strength, goalie_strength=self.goalie_strength,
                         frozen=True)

    def params(self) -> ServerParams:
        return ServerParams.from_reply(self.server_params)

    def server_args(self) -> tuple[str, ...]:
        out: list[str] = []
        for name, value in self.server_params.items():
            out += ["--param", f"{name}={value}"]
        return tuple(out)


class _Resources:
    """What must be released: the bus session and the process set (also by the finalizer)."""

    def __init__(self) -> None:
        self.bus: EnvBus | None = None
        self.procs: processes.ProcessSet | None = None

    def close(self) -> None:
        bus, procs, self.bus, self.procs = self.bus, self.procs, None, None
        if bus is not None:
            bus.close()
        if procs is not None:
            procs.close()


def _close_at_exit(res: _Resources) -> None:
    """Close ``res`` when the interpreter exits, before it waits for its non-daemon threads (zenoh's
    callback threads live until their session closes, so an atexit handler would never be reached:
    threading's own exit hook, the one concurrent.futures uses, runs first)."""
    hook = getattr(threading, "_register_atexit", None)
    if hook is not None:
        try:
            hook(res.close)
            return
        except RuntimeError:   # the interpreter is already shutting down
            pass
    atexit.register(res.close)


class FreeKickEnv(ParallelEnv):
    """The free-kick scenario as a PettingZoo ParallelEnv (see the module docstring)."""

    metadata = {"name": "freekick_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any):
        if config is not None and kwargs:
            raise TypeError("give either an EnvConfig or keyword arguments, not both")
        self.config = cfg = config if config is not None else EnvConfig(**kwargs)
        self.possible_agents = list(cfg.agents)
        self.agents: list[str] = []
        self.render_mode = None
        self._params = cfg.params()
        self._spaces = {pid: make_spaces(pid, cfg.action_level, cfg.observation, self._params, cfg.max_cycles)
                        for pid in cfg.agents}
        self._noop = {pid: noop_low_action(s.action) for pid, s in self._spaces.items()} \
            if cfg.action_level == "low" else {}
        self._valid = {pid: action_checker(s.action) for pid, s in self._spaces.items()} \
            if cfg.action_level == "low" else {}
        self._res = _Resources()
        self._finalizer = weakref.finalize(self, self._res.close)
        _close_at_exit(self._res)
        self._players: dict[str, Any] = {}
        self._pending: dict[str, Sense] = {}
        self._events: list[dict] = []
        self._look: Look | None = None
        self._cycle = -1
        self._episode: int | None = None   # the episode in flight (after its "go"), else None
        self._go_cycle = 0
        self.seed_in_use: int | None = None
        self._fresh: tuple[int, dict, dict] | None = None   # (seed, obs, infos) at a fresh run's first go
        self.restarts = 0
        self.last_restart_s = 0.0

    # ---------------------------------------------------------------- PettingZoo API
    def observation_space(self, agent: str):
        return self._spaces[agent].observation

    def action_space(self, agent: str):
        return self._spaces[agent].action

    @property
    def run_id(self) -> str | None:
        procs = self._res.procs
        return procs.run_id if procs is not None else None

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.agents = list(self.possible_agents)
        fresh, self._fresh = self._fresh, None
        if fresh is not None and seed is not None and fresh[0] == int(seed):
            # still at the first "go" of a fresh run of this seed, nothing played since: that is the
            # state a restart would reach again, so it is returned without one
            self._fresh = fresh
            return copy.deepcopy(fresh[1]), copy.deepcopy(fresh[2])
        restart = seed is not None or self._res.procs is None
        if restart:
            self._restart(self.config.seed if seed is None else int(seed))
        elif self._episode is not None:
            self._play_out()
        infos = self._run_to_go()
        obs = self._observe()
        if restart:
            self._fresh = (self.seed_in_use, copy.deepcopy(obs), copy.deepcopy(infos))
        return obs, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset() before step()")
        self._fresh = None
        cfg = self.config
        if cfg.action_level == "cells":
            for pid in self.agents:
                if pid not in actions:
                    raise ValueError(f"no cell for {pid}: the cell level needs one action per agent")
                cell = actions[pid]
                if not self._spaces[pid].action.contains(cell):
                    raise ValueError(f"action for {pid}: {cell!r} is not a cell 0..{self._spaces[pid].action.n - 1}")
                self._players[pid].next_cell = int(cell)
            self._advance()
            end = self._end_event()
            while end is None:
                self._advance()
                end = self._end_event()
        else:
            self._advance({pid: self._low_action(pid, actions.get(pid)) for pid in self.agents})
            end = self._end_event()
        obs = self._observe()
        live = list(self.agents)
        if end is None:
            zero = dict.fromkeys(live, 0.0)
            return obs, zero, dict.fromkeys(live, False), dict.fromkeys(live, False), {p: {} for p in live}
        outcome = Outcome.from_event(end)
        self._episode = None
        reward = float(cfg.reward_fn(outcome)) if cfg.reward_fn is not None else outcome.reward
        truncated = outcome.aborted or (cfg.action_level == "low" and outcome.end == OUT_OF_TIME)
        info = {"episode": outcome.episode, "outcome": outcome.outcome, "end": outcome.end, "pass": outcome.passed,
                "shot": outcome.shot, "aborted": outcome.aborted}
        self.agents = []
        return (obs, dict.fromkeys(live, reward), dict.fromkeys(live, not truncated), dict.fromkeys(live, truncated),
                {p: dict(info) for p in live})

    def close(self) -> None:
        self.agents = []
        self._fresh = None
        self._res.close()

    # ---------------------------------------------------------------- the run
    def _restart(self, seed: int) -> None:
        cfg = self.config
        t0 = time.monotonic()
        self._res.close()
        run = cfg.run(seed)
        builtin = tuple(p for p in PLAYER_IDS if p not in cfg.agents)
        try:
            procs = processes.start(run, builtin, cfg.connect, cfg.idle_timeout, cfg.server_args(),
                                    keep_in=None if cfg.log_dir is None else Path(cfg.log_dir))
        except (LaunchError, OSError) as exc:
            raise EnvError(f"cannot start the env's processes: {exc}") from None
        self._res.procs = procs
        self._players = {pid: self._make_player(pid, run) for pid in cfg.agents}
        try:
            self._res.bus = EnvBus(procs.endpoint, procs.run_id, self._players, procs.lowlatency,
                                   looks=cfg.observation == "fullstate", wait_s=cfg.start_timeout)
        except BusError as exc:
            self._check_processes()
            self._res.close()
            raise EnvError(f"the env could not join its run {procs.run_id}: {exc}") from None
        self._pending, self._events, self._look = {}, [], None
        self._cycle, self._episode = -1, None
        self.seed_in_use = seed
        self.restarts += 1
        self.last_restart_s = time.monotonic() - t0

    def _make_player(self, pid: str, run: RunConfig):
        side, unum = pid[0], int(pid[1:])
        if self.config.action_level == "cells":
            return CELL_AGENTS[pid](side, unum, experiment=run.experiment, seed=run.seed, trial=run.trial,
                                    frozen=True)
        return LowAgent(side, unum, ROLES[pid], ROLES[pid] == "goalie")

    def _check_processes(self) -> None:
        procs = self._res.procs
        if procs is not None:
            try:
                procs.check()
            except LaunchError as exc:
                raise EnvError(str(exc)) from None

    def _get(self, q: queue.SimpleQueue, deadline: float, what: str):
        while True:
            try:
                return q.get(timeout=max(0.01, min(0.5, deadline - time.monotonic())))
            except queue.Empty:
                self._check_processes()
                if time.monotonic() >= deadline:
                    procs = self._res.procs
                    tail = procs.supervisor.log_tail("server", 2) if procs is not None else ""
                    raise EnvError(f"no {what} in time (run {self.run_id}; the server's log: {tail or '-'})") from None

    def _collect(self) -> None:
        """Take in the next cycle's sense of every agent (and its look, for full-state observations)."""
        bus = self._res.bus
        if bus is None:
            raise RuntimeError("the env is closed: call reset()")
        # the run's first cycle waits for every process to start and join (a start cost)
        wait = self.config.start_timeout if self._cycle < 0 else self.config.step_timeout
        deadline = time.monotonic() + wait
        senses: dict[str, Sense] = {}
        for pid, link in bus.links.items():
            s = self._get(link.inbox, deadline, f"sense for {pid}")
            while s.cycle <= self._cycle:
                s = self._get(link.inbox, deadline, f"sense for {pid}")
            senses[pid] = s
        top = max(s.cycle for s in senses.values())
        for pid, s in senses.items():   # an agent's cycle lost (a timeout): bring the others level
            while s.cycle < top:
                s = self._get(bus.links[pid].inbox, deadline, f"sense for {pid}")
            senses[pid] = s
        self._cycle, self._pending = top, senses
        if bus.looks is not None:
            look = self._get(bus.looks, deadline, "look")
            while look.cycle < top:
                look = self._get(bus.looks, deadline, "look")
            self._look = look
        events: list[dict] = []
        for s in senses.values():
            for h in s.hear or ():
                if h.sender == "trainer" and isinstance(h.msg, dict) and h.msg not in events:
                    events.append(h.msg)
        self._events = events

    def _answer(self, low: dict[str, dict] | None = None) -> None:
        """Answer the pending senses: the agents' own commands, or the user's low-level ones (the
        agent, whose command would not be used, is then skipped: it takes the run up again at the
        end of the episode, whose sense it sees with the next setup)."""
        bus = self._res.bus
        for pid, sense in self._pending.items():
            if low is not None and pid in low:
                cmd = low_cmd(low[pid], sense.cycle)
            else:
                cmd = self._players[pid].act(sense)
            bus.links[pid].send(cmd)
        self._pending = {}

    def _advance(self, low: dict[str, dict] | None = None) -> None:
        self._answer(low)
        self._collect()

    def _event(self, kind: str) -> dict | None:
        for ev in self._events:
            if ev.get("ev") == kind and isinstance(ev.get("ep"), int):
                return ev
        return None

    def _end_event(self) -> dict | None:
        for ev in self._events:
            if ev.get("ev") in ("end", "abort") and ev.get("ep") == self._episode:
                return ev
        return None

    def _run_to_go(self) -> dict[str, dict]:
        while True:
            if not self._pending:
                self._collect()
            go = self._event("go")
            if go is not None:
                break
            self._answer()
        self._episode, self._go_cycle = int(go["ep"]), self._cycle
        infos: dict[str, dict] = {}
        for pid, sense in self._pending.items():
            info: dict[str, Any] = {"episode": self._episode}
            if self.config.action_level == "cells":
                info["situation"] = self._players[pid].situation_after(sense)
            infos[pid] = info
        return infos

    def _play_out(self) -> None:
        """Play the episode in flight to its end (reset() before the episode ended)."""
        while self._end_event() is None:
            self._advance()
        self._episode = None

    def _low_action(self, pid: str, action: dict | None) -> dict:
        full = dict(self._noop[pid])
        if action is not None:
            if not isinstance(action, dict):
                raise ValueError(f"action for {pid}: the low level takes a dict, got {type(action).__name__}")
            unknown = set(action) - set(full)
            if unknown:
                raise ValueError(f"action for {pid}: unknown keys {sorted(unknown)}")
            full.update(action)
        if not self._valid[pid](full):
            raise ValueError(f"action for {pid} is outside its action space (the server's limits): {action!r}")
        return full

    def _observe(self) -> dict[str, dict]:
        t = self._cycle - self._go_cycle if self._episode is not None else 0
        obs = {}
        for pid, sense in self._pending.items():
            space = self._spaces[pid].observation
            if self.config.observation == "sense":
                obs[pid] = sense_obs(space, sense, pid[0], t, self._params, self.config.max_cycles)
            else:
                obs[pid] = fullstate_obs(space, sense, self._look, t, self._params, self.config.max_cycles)
        return obs
