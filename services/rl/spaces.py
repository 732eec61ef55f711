"""The env's Gymnasium spaces and the conversions between them and the wire messages.

Actions
-------
* ``"cells"``: ``Discrete(35)``, the paper's macro action (services.learning.cells: 0..34, the goal
  cells included), chosen once per episode at t = 0 and played by the learners' own skills.
* ``"low"``: one cycle's :class:`common.protocol.PlayerCmd` as a ``Dict``:

  ==========  ==========================================  ===========================================
  key         space                                       meaning
  ==========  ==========================================  ===========================================
  ``body``    ``Discrete(4)`` (``Discrete(5)``, goalie)   0 none, 1 dash, 2 turn, 3 kick, (4 catch)
  ``dash``    ``Box([minpower, min_dash_angle],           dash power and direction (deg, rel. body)
              [maxpower, max_dash_angle])``
  ``turn``    ``Box(minmoment, maxmoment, (1,))``         turn moment (deg)
  ``kick``    ``Box([0, -180], [maxpower, 180])``         kick power and direction (deg, rel. body)
  ``catch``   ``Box(min_catch_angle, max_catch_angle)``   goalie only: catch direction (deg)
  ``neck``    ``Box(minneckmoment, maxneckmoment, (1,))`` turn_neck moment (0: none)
  ``view``    ``Discrete(4)``                             0 keep, 1 narrow, 2 normal, 3 wide
  ``say``     ``Text(say_msg_size, min_length=0,          "" says nothing; the server's alphabet
              charset=the say alphabet)``                 and length limit (PROTOCOL.md)
  ==========  ==========================================  ===========================================

  The bounds are the server's parameters (sim_server/params.py with the env's overrides), so an
  action inside the space is one the server accepts unclipped; the env refuses one outside it.
  Keys left out of an action dict mean "nothing" (no body command, no neck turn, ...).

Observations
------------
Both kinds are ``Dict`` spaces of fixed-size float32 arrays; what was not seen is zero with its mask 0.

* ``"sense"``: the agent's own noisy, view-limited perception of this cycle (PROTOCOL.md's sense):
  ``self`` (x, y, body, neck, stamina, effort, speed, speed_dir), ``view``, ``ball`` (dist, dir,
  dist_chg, dir_chg, relative to the head) with ``ball_seen``, ``players`` (up to 3 others: dist,
  dir, body, side 0 unknown / 1 own team / 2 other team, unum 0 unknown, goalie) with
  ``players_seen``;
* ``"fullstate"``: the true state of the same cycle (the trainer's look): ``ball`` (x, y, vx, vy),
  ``players`` in the order l1, l2, r1, r2 (x, y, vx, vy, body, neck, stamina) with
  ``players_present``.

Both also carry ``mode`` (index into :data:`PLAY_MODES`), ``t`` (cycles since the episode's "go")
and what the agent heard from players this cycle: ``hear_from`` (0 nobody, else 1 + the index of
the speaker in :data:`PLAYER_IDS`) and ``hear_msg`` (the messages, "" for an empty slot).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from common.protocol import PLAY_MODES as _PLAY_MODES
from common.protocol import SAY_ALPHABET, Look, PlayerCmd, Sense
from services.learning import N_CELLS
from sim_server.params import ServerParams

ACTION_LEVELS = ("cells", "low")
OBSERVATIONS = ("sense", "fullstate")
PLAYER_IDS = ("l1", "l2", "r1", "r2")
ROLES = {"l1": "kicker", "l2": "receiver", "r1": "goalie", "r2": "defender"}
PLAY_MODES = tuple(sorted(_PLAY_MODES))
_MODE_INDEX = {m: i for i, m in enumerate(PLAY_MODES)}
BODY_COMMANDS = ("none", "dash", "turn", "kick", "catch")
VIEWS = (None, "narrow", "normal", "wide")
_VIEW_INDEX = {"narrow": 0, "normal": 1, "wide": 2}
SAY_CHARSET = "".join(sorted(SAY_ALPHABET))
MAX_SEEN = 3       # the other players a sense can show
HEAR_SLOTS = 2     # player messages heard in one cycle (hear_max from each team)
POS_LIMIT = 200.0  # metres: bound of positions and distances (clipped into it)
VEL_LIMIT = 10.0   # metres per cycle
CHG_LIMIT = 360.0  # dist_chg, dir_chg


def _box(low, high, shape=None) -> spaces.Box:
    return spaces.Box(np.asarray(low, np.float32) if shape is None else np.float32(low),
                      np.asarray(high, np.float32) if shape is None else np.float32(high),
                      shape=shape, dtype=np.float32)


@dataclass(frozen=True)
class SpaceSet:
    """The spaces of one agent, built once (PettingZoo wants the same object every call)."""

    action: spaces.Space
    observation: spaces.Dict


def hear_spaces(params: ServerParams) -> dict[str, spaces.Space]:
    text = spaces.Text(int(params.say_msg_size), min_length=0, charset=SAY_CHARSET)
    return {"hear_from": spaces.MultiDiscrete([len(PLAYER_IDS) + 1] * HEAR_SLOTS),
            "hear_msg": spaces.Tuple([text] * HEAR_SLOTS)}


def common_spaces(params: ServerParams, max_cycles: int) -> dict[str, spaces.Space]:
    return {"mode": spaces.Discrete(len(PLAY_MODES)), "t": spaces.Discrete(max_cycles + 2), **hear_spaces(params)}


def sense_space(params: ServerParams, max_cycles: int) -> spaces.Dict:
    a = 180.0
    self_low = [-POS_LIMIT, -POS_LIMIT, -a, float(params.minneckang), 0.0, 0.0, 0.0, -a]
    self_high = [POS_LIMIT, POS_LIMIT, a, float(params.maxneckang), float(params.stamina_max), 1.0, VEL_LIMIT, a]
    return spaces.Dict({
        "self": _box(self_low, self_high),
        "view": spaces.Discrete(3),
        "ball": _box([0.0, -a, -CHG_LIMIT, -CHG_LIMIT], [POS_LIMIT, a, CHG_LIMIT, CHG_LIMIT]),
        "ball_seen": spaces.Discrete(2),
        "players": _box(np.tile([0.0, -a, -a, 0.0, 0.0, 0.0], (MAX_SEEN, 1)),
                        np.tile([POS_LIMIT, a, a, 2.0, 11.0, 1.0], (MAX_SEEN, 1))),
        "players_seen": spaces.MultiBinary(MAX_SEEN),
        **common_spaces(params, max_cycles),
    })


def fullstate_space(params: ServerParams, max_cycles: int) -> spaces.Dict:
    a = 180.0
    row_low = [-POS_LIMIT, -POS_LIMIT, -VEL_LIMIT, -VEL_LIMIT, -a, float(params.minneckang), 0.0]
    row_high = [POS_LIMIT, POS_LIMIT, VEL_LIMIT, VEL_LIMIT, a, float(params.maxneckang), float(params.stamina_max)]
    return spaces.Dict({
        "ball": _box([-POS_LIMIT, -POS_LIMIT, -VEL_LIMIT, -VEL_LIMIT], [POS_LIMIT, POS_LIMIT, VEL_LIMIT, VEL_LIMIT]),
        "players": _box(np.tile(row_low, (len(PLAYER_IDS), 1)), np.tile(row_high, (len(PLAYER_IDS), 1))),
        "players_present": spaces.MultiBinary(len(PLAYER_IDS)),
        **common_spaces(params, max_cycles),
    })


def low_action_space(params: ServerParams, goalie: bool) -> spaces.Dict:
    p = params
    parts: dict[str, spaces.Space] = {
        "body": spaces.Discrete(5 if goalie else 4),
        "dash": _box([p.minpower, p.min_dash_angle], [p.maxpower, p.max_dash_angle]),
        "turn": _box(p.minmoment, p.maxmoment, (1,)),
        "kick": _box([0.0, -180.0], [p.maxpower, 180.0]),
        "neck": _box(p.minneckmoment, p.maxneckmoment, (1,)),
        "view": spaces.Discrete(len(VIEWS)),
        "say": spaces.Text(int(p.say_msg_size), min_length=0, charset=SAY_CHARSET),
    }
    if goalie:
        parts["catch"] = _box(p.min_catch_angle, p.max_catch_angle, (1,))
    return spaces.Dict(parts)


def make_spaces(pid: str, level: str, observation: str, params: ServerParams, max_cycles: int) -> SpaceSet:
    action = spaces.Discrete(N_CELLS) if level == "cells" else low_action_space(params, ROLES[pid] == "goalie")
    obs = sense_space(params, max_cycles) if observation == "sense" else fullstate_space(params, max_cycles)
    return SpaceSet(action, obs)


# ------------------------------------------------------------------------------------ actions
def noop_low_action(space: spaces.Dict) -> dict[str, Any]:
    """The low-level action that does nothing (what a key left out of an action means)."""
    out: dict[str, Any] = {}
    for key, sub in space.spaces.items():
        if isinstance(sub, spaces.Box):
            out[key] = np.zeros(sub.shape, np.float32)
        elif isinstance(sub, spaces.Text):
            out[key] = ""
        else:
            out[key] = 0
    return out


def low_cmd(action: dict[str, Any], cycle: int) -> PlayerCmd:
    """A validated low-level action as the cycle's PlayerCmd."""
    cmd = PlayerCmd(cycle)
    kind = BODY_COMMANDS[int(action["body"])]
    if kind == "dash":
        power, direction = (float(v) for v in np.asarray(action["dash"]).reshape(2))
        cmd.body = ["dash", power, direction]
    elif kind == "turn":
        cmd.body = ["turn", float(np.asarray(action["turn"]).reshape(1)[0])]
    elif kind == "kick":
        power, direction = (float(v) for v in np.asarray(action["kick"]).reshape(2))
        cmd.body = ["kick", power, direction]
    elif kind == "catch":
        cmd.body = ["catch", float(np.asarray(action["catch"]).reshape(1)[0])]
    neck = float(np.asarray(action["neck"]).reshape(1)[0])
    if neck != 0.0:
        cmd.neck = neck
    cmd.view = VIEWS[int(action["view"])]
    say = action["say"]
    if say:
        cmd.say = str(say)
    return cmd


# ------------------------------------------------------------------------------- observations
def _norm(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def _heard(sense: Sense, params: ServerParams) -> dict[str, Any]:
    senders = np.zeros(HEAR_SLOTS, np.int64)
    msgs = [""] * HEAR_SLOTS
    k = 0
    size = int(params.say_msg_size)
    for h in sense.hear or ():
        if k >= HEAR_SLOTS or h.sender not in PLAYER_IDS or not isinstance(h.msg, str):
            continue
        text = "".join(c for c in h.msg if c in SAY_ALPHABET)[:size]
        senders[k] = PLAYER_IDS.index(h.sender) + 1
        msgs[k] = text
        k += 1
    return {"hear_from": senders, "hear_msg": tuple(msgs)}


def _common(sense: Sense, t: int, params: ServerParams, max_cycles: int) -> dict[str, Any]:
    return {"mode": _MODE_INDEX.get(sense.mode, _MODE_INDEX["play_on"]), "t": min(max(t, 0), max_cycles + 1),
            **_heard(sense, params)}


def _clip(space: spaces.Box, values) -> np.ndarray:
    """``values`` (finite: the codec refuses anything else) clipped into the box, as float32."""
    lo, hi = _bounds(space)
    if len(space.shape) == 1:
        return np.array([hi[i] if v > hi[i] else lo[i] if v < lo[i] else v for i, v in enumerate(values)],
                        np.float32)
    return np.clip(np.asarray(values, np.float32).reshape(space.shape), space.low, space.high)


def _bounds(space: spaces.Box) -> tuple[list[float], list[float]]:
    """The box's bounds as Python lists (kept on the space: read once per observation)."""
    b = getattr(space, "_fk_bounds", None)
    if b is None:
        b = space._fk_bounds = (space.low.ravel().tolist(), space.high.ravel().tolist())
    return b


def action_checker(space: spaces.Dict):
    """A fast ``space.contains`` for a complete low-level action dict (the same answer: the bounds,
    the shapes, the Discrete ranges, the Text length and alphabet), about ten times quicker than
    gymnasium's, which matters at one call per agent and cycle."""
    checks = []
    for key, sub in space.spaces.items():
        if isinstance(sub, spaces.Box):
            lo, hi = _bounds(sub)
            checks.append((key, "box", (sub.shape, lo, hi)))
        elif isinstance(sub, spaces.Discrete):
            checks.append((key, "discrete", (int(sub.start), int(sub.start + sub.n))))
        else:
            checks.append((key, "text", (sub.min_length, sub.max_length, frozenset(sub.character_set))))
    keys = frozenset(space.spaces)

    def check(action: dict) -> bool:
        if action.keys() != keys:
            return False
        for key, kind, arg in checks:
            v = action[key]
            if kind == "box":
                shape, lo, hi = arg
                try:
                    arr = np.asarray(v, np.float32)
                except (TypeError, ValueError):
                    return False
                if arr.shape != shape:
                    return False
                for x, a, b in zip(arr.ravel().tolist(), lo, hi, strict=True):
                    if not a <= x <= b:   # also False for NaN
                        return False
            elif kind == "discrete":
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not arg[0] <= int(v) < arg[1]:
                    return False
            else:
                if not isinstance(v, str) or not arg[0] <= len(v) <= arg[1] or not set(v) <= arg[2]:
                    return False
        return True

    return check


def sense_obs(space: spaces.Dict, sense: Sense, side: str, t: int, params: ServerParams,
              max_cycles: int) -> dict[str, Any]:
    """The ``"sense"`` observation of one sense message."""
    me = sense.me
    obs: dict[str, Any] = {
        "self": _clip(space["self"], [me.x, me.y, _norm(me.body), me.neck, me.stamina, me.effort, me.speed,
                                      _norm(me.speed_dir)]),
        "view": _VIEW_INDEX.get(me.view, 1),
    }
    b = sense.ball
    if b is not None:
        obs["ball"] = _clip(space["ball"], [b.dist, b.dir, b.dist_chg or 0.0, b.dir_chg or 0.0])
        obs["ball_seen"] = 1
    else:
        obs["ball"] = np.zeros(4, np.float32)
        obs["ball_seen"] = 0
    rows = np.zeros((MAX_SEEN, 6), np.float32)
    seen = np.zeros(MAX_SEEN, np.int8)
    for i, p in enumerate(sense.players[:MAX_SEEN]):
        team = 0.0 if p.side is None else (1.0 if p.side == side else 2.0)
        rows[i] = [p.dist, p.dir, _norm(p.body) if p.body is not None else 0.0, team, float(p.unum or 0),
                   1.0 if p.goalie else 0.0]
        seen[i] = 1
    obs["players"] = _clip(space["players"], rows)
    obs["players_seen"] = seen
    obs.update(_common(sense, t, params, max_cycles))
    return obs


def fullstate_obs(space: spaces.Dict, sense: Sense, look: Look, t: int, params: ServerParams,
                  max_cycles: int) -> dict[str, Any]:
    """The ``"fullstate"`` observation: the look of the sense's cycle, with the sense's hearing."""
    rows = np.zeros((len(PLAYER_IDS), 7), np.float32)
    present = np.zeros(len(PLAYER_IDS), np.int8)
    for p in look.players:
        if p.id in PLAYER_IDS:
            i = PLAYER_IDS.index(p.id)
            rows[i] = [p.x, p.y, p.vx, p.vy, _norm(p.body), p.neck, p.stamina]
            present[i] = 1
    ball = look.ball
    obs = {"ball": _clip(space["ball"], [ball.x, ball.y, ball.vx, ball.vy]),
           "players": _clip(space["players"], rows), "players_present": present}
    obs.update(_common(sense, t, params, max_cycles))
    return obs
