"""The wire messages of PROTOCOL.md (version 1) and the one msgpack codec.

Every payload is a msgpack map with string keys.  Each message is a small typed dataclass with
``to_wire()`` (a plain dict ready for msgpack) and ``from_wire(dict)`` (validating).  The codec
functions :func:`encode` and :func:`decode` are the only place that calls msgpack.  A sense or a look
in the exact byte layout of the server's encoders is decoded by a fast path that reads those bytes
directly with the same checks (the last section below); any other bytes go through msgpack and
``from_wire``.

``decode`` never raises: untrusted bytes give either the message or a :class:`DecodeError`
naming the first problem found (not msgpack, not a map, missing field, wrong type, NaN or
infinite number, unknown command, ...).  A receive loop can therefore do::

    msg = decode(sample.payload.to_bytes(), PlayerCmd)
    if not msg:            # DecodeError is falsy
        counters["malformed"] += 1
        return

Range clipping (a kick power of 300, say) is *not* a decoding error: the server clips as
rcssserver does.  Structural problems are.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from typing import Any, TypeVar

import msgpack

PROTOCOL_VERSION = 1
#: the length of a join token (InitReply.token, the attachment of every cmd of a client that asked for one)
JOIN_TOKEN_BYTES = 16

#: rcssserver's say alphabet: ``[-0-9a-zA-Z ().+*/?<>_]`` (74 symbols).
SAY_ALPHABET: frozenset[str] = frozenset(
    "-0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ ().+*/?<>_"
)

#: rcssserver's play-mode names (``PLAYMODE_STRINGS``), both sides where a side exists.
_SIDED = (
    "kick_off", "kick_in", "free_kick", "corner_kick", "goal_kick", "goal", "offside",
    "penalty_kick", "foul_charge", "foul_push", "foul_multiple_attack", "foul_ballout",
    "back_pass", "free_kick_fault", "catch_fault", "indirect_free_kick", "penalty_setup",
    "penalty_ready", "penalty_taken", "penalty_miss", "penalty_score", "illegal_defense",
)
PLAY_MODES: frozenset[str] = frozenset(
    ["before_kick_off", "time_over", "play_on", "drop_ball", "first_half_over", "pause", "human_judge"]
    + [f"{m}_{s}" for m in _SIDED for s in ("l", "r")]
)

VIEW_WIDTHS: frozenset[str] = frozenset({"narrow", "normal", "wide"})
SIDES: frozenset[str] = frozenset({"l", "r"})
CLIENT_KINDS: frozenset[str] = frozenset({"player", "trainer"})
#: PROTOCOL.md's event types, plus the roster events "left" and "joined" (docs/protocol-extensions.md)
EVENT_TYPES: frozenset[str] = frozenset({"kick", "catch", "goal", "out", "offside", "collision", "left", "joined"})

#: body command name -> (minimum, maximum) number of numeric arguments.
BODY_COMMANDS: dict[str, tuple[int, int]] = {
    "dash": (1, 2),
    "turn": (1, 1),
    "kick": (2, 2),
    "catch": (1, 1),
    "move": (2, 2),
}

_MAX_INT = 2**53  # larger "integers" are treated as garbage
_PLAYER_ID = re.compile(r"^[lr](?:[1-9]|1[0-1])$")


def say_problem(msg: Any, max_len: int = 10) -> str | None:
    """Return why ``msg`` may not be said by a player, or None when it is a valid say."""
    if not isinstance(msg, str):
        return "say must be a string"
    if len(msg) > max_len:
        return f"say is {len(msg)} characters, more than say_msg_size {max_len}"
    if not msg:
        return "say is empty"
    bad = sorted(set(msg) - SAY_ALPHABET)
    if bad:
        return f"say has characters outside the say alphabet: {''.join(bad)!r}"
    return None


# --------------------------------------------------------------------------------------
# Validation helpers (raise _Invalid; decode() turns it into a DecodeError)
# --------------------------------------------------------------------------------------
class _Invalid(Exception):
    pass


def _map(value: Any, what: str) -> dict:
    if not isinstance(value, dict):
        raise _Invalid(f"{what} must be a map, got {type(value).__name__}")
    return value


def _req(d: dict, key: str, what: str) -> Any:
    try:
        return d[key]
    except KeyError:
        raise _Invalid(f"{what}: missing field {key!r}") from None


def _num_value(v: Any, what: str, key: str = "") -> float:
    # fast paths first: this runs for every number of every message
    t = type(v)
    if t is float:
        if v - v == 0.0:  # finite (inf - inf and nan - nan are nan)
            return v
        raise _Invalid(f"{what}{'.' + key if key else ''} must be finite")
    if t is int:
        if -_MAX_INT <= v <= _MAX_INT:
            return float(v)
        raise _Invalid(f"{what}{'.' + key if key else ''} is out of range")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _Invalid(f"{what}{'.' + key if key else ''} must be a number, got {type(v).__name__}")
    return _num_value(float(v) if isinstance(v, float) else int(v), what, key)  # subclasses of int/float


def _finite(values: tuple) -> bool:
    """True when every value is a finite float or an int within range (the common, valid case)."""
    for v in values:
        t = type(v)
        if t is float:
            if v - v != 0.0:
                return False
        elif t is not int or not -_MAX_INT <= v <= _MAX_INT:
            return False
    return True


def _num(d: dict, key: str, what: str) -> float:
    try:
        v = d[key]
    except KeyError:
        raise _Invalid(f"{what}: missing field {key!r}") from None
    return _num_value(v, what, key)


def _opt_num(d: dict, key: str, what: str) -> float | None:
    v = d.get(key)
    return None if v is None else _num_value(v, what, key)


def _int_value(v: Any, what: str, key: str = "") -> int:
    if type(v) is int and -_MAX_INT <= v <= _MAX_INT:
        return v
    if isinstance(v, bool) or not isinstance(v, int):
        raise _Invalid(f"{what}{'.' + key if key else ''} must be an integer, got {type(v).__name__}")
    if abs(v) > _MAX_INT:
        raise _Invalid(f"{what}{'.' + key if key else ''} is out of range")
    return int(v)


def _int(d: dict, key: str, what: str) -> int:
    try:
        v = d[key]
    except KeyError:
        raise _Invalid(f"{what}: missing field {key!r}") from None
    return _int_value(v, what, key)


def _opt_int(d: dict, key: str, what: str) -> int | None:
    v = d.get(key)
    return None if v is None else _int_value(v, what, key)


def _str(d: dict, key: str, what: str, allowed: frozenset[str] | None = None) -> str:
    try:
        v = d[key]
    except KeyError:
        raise _Invalid(f"{what}: missing field {key!r}") from None
    if type(v) is not str:
        raise _Invalid(f"{what}.{key} must be a string, got {type(v).__name__}")
    if allowed is not None and v not in allowed:
        raise _Invalid(f"{what}.{key} has unknown value {v[:40]!r}")
    return v


def _opt_str(d: dict, key: str, what: str, allowed: frozenset[str] | None = None) -> str | None:
    if d.get(key) is None:
        return None
    return _str(d, key, what, allowed)


def _bool(d: dict, key: str, what: str, default: bool | None = None) -> bool:
    v = d.get(key, default)
    if v is True or v is False:
        return v
    if not isinstance(v, bool):
        raise _Invalid(f"{what}.{key} must be a boolean")
    return v


def _list(d: dict, key: str, what: str, default: list | None = None) -> list:
    v = d.get(key, default)
    if v is None and default is not None:
        v = default
    if not isinstance(v, list):
        raise _Invalid(f"{what}.{key} must be a list")
    return v


# --------------------------------------------------------------------------------------
# Joining and status
# --------------------------------------------------------------------------------------
@dataclass(slots=True)
class InitRequest:
    """Query payload on ``fk/{run}/server/init``."""

    protocol: int
    client: str
    side: str = "l"
    unum: int = 0
    role: str = ""
    goalie: bool = False
    #: extension: the client attaches the join token of the reply to every cmd it puts
    #: (docs/protocol-extensions.md "Join tokens"); absent on the wire when False
    token: bool = False
    #: extension: the client hosts its role in this many games over the batch keys (``--games``,
    #: docs/protocol-extensions.md); None (absent on the wire): the one game of PROTOCOL.md
    games: int | None = None

    def to_wire(self) -> dict:
        wire = {"protocol": self.protocol, "client": self.client, "side": self.side,
                "unum": self.unum, "role": self.role, "goalie": self.goalie}
        if self.token:
            wire["token"] = True
        if self.games is not None:
            wire["games"] = self.games
        return wire

    @classmethod
    def from_wire(cls, d: dict) -> InitRequest:
        w = "init"
        client = _str(d, "client", w, CLIENT_KINDS)
        token = _bool(d, "token", w, False)
        games = _opt_int(d, "games", w)
        if games is not None and games < 1:
            raise _Invalid(f"{w}.games must be at least 1, got {games}")
        if client == "trainer":
            return cls(protocol=_int(d, "protocol", w), client=client,
                       side=d.get("side") if d.get("side") in SIDES else "l",
                       unum=0, role=d.get("role") if isinstance(d.get("role"), str) else "trainer",
                       goalie=False, token=token, games=games)
        return cls(protocol=_int(d, "protocol", w), client=client, side=_str(d, "side", w, SIDES),
                   unum=_int(d, "unum", w), role=_str(d, "role", w), goalie=_bool(d, "goalie", w, False),
                   token=token, games=games)


@dataclass(slots=True)
class InitReply:
    """Reply to an :class:`InitRequest`."""

    ok: bool
    id: str | None = None
    cycle: int | None = None
    server_params: dict | None = None
    error: str | None = None
    #: extension: the join token (JOIN_TOKEN_BYTES random bytes) to attach to every cmd, when the
    #: request asked for one
    token: bytes | None = None
    #: extension, on a refusal: a later attempt may succeed (the joiner's liveliness token not seen yet)
    retry: bool = False

    def to_wire(self) -> dict:
        if self.ok:
            d = {"ok": True, "id": self.id, "cycle": self.cycle, "server_params": self.server_params or {}}
            if self.token is not None:
                d["token"] = self.token
            return d
        d = {"ok": False, "error": self.error or "refused"}
        if self.retry:
            d["retry"] = True
        return d

    @classmethod
    def from_wire(cls, d: dict) -> InitReply:
        w = "init reply"
        if _bool(d, "ok", w):
            params = d.get("server_params") or {}
            _map(params, "init reply.server_params")
            token = d.get("token")
            if token is not None and not (isinstance(token, bytes) and len(token) == JOIN_TOKEN_BYTES):
                raise _Invalid(f"{w}.token must be {JOIN_TOKEN_BYTES} bytes")
            return cls(ok=True, id=_str(d, "id", w), cycle=_int(d, "cycle", w), server_params=params, token=token)
        return cls(ok=False, error=_str(d, "error", w), retry=_bool(d, "retry", w, False))


@dataclass(slots=True)
class StatusReply:
    """Reply on ``fk/{run}/server/status``: cycle, mode, participants and counters."""

    run: str
    cycle: int
    mode: str
    synch: bool
    participants: list[str] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)

    def to_wire(self) -> dict:
        return {"run": self.run, "cycle": self.cycle, "mode": self.mode, "synch": self.synch,
                "participants": list(self.participants), "counters": dict(self.counters)}

    @classmethod
    def from_wire(cls, d: dict) -> StatusReply:
        w = "status"
        parts = _list(d, "participants", w, [])
        if not all(isinstance(p, str) for p in parts):
            raise _Invalid("status.participants must be strings")
        counters = _map(d.get("counters", {}), "status.counters")
        return cls(run=_str(d, "run", w), cycle=_int(d, "cycle", w), mode=_str(d, "mode", w),
                   synch=_bool(d, "synch", w, True), participants=parts,
                   counters={str(k): _int_value(v, "status.counters", str(k)) for k, v in counters.items()})


# --------------------------------------------------------------------------------------
# Perception (server -> player)
# --------------------------------------------------------------------------------------
@dataclass(slots=True)
class SelfState:
    """The player's own noisy localisation and body state."""

    x: float
    y: float
    body: float
    neck: float
    stamina: float = 8000.0
    effort: float = 1.0
    speed: float = 0.0
    speed_dir: float = 0.0
    view: str = "normal"

    def to_wire(self) -> dict:
        return {"x": self.x, "y": self.y, "body": self.body, "neck": self.neck, "stamina": self.stamina,
                "effort": self.effort, "speed": self.speed, "speed_dir": self.speed_dir, "view": self.view}

    @classmethod
    def from_wire(cls, d: dict) -> SelfState:
        w = "sense.self"
        _map(d, w)
        try:  # fast path: a well-formed message (the slow path below names the first problem)
            nums = (d["x"], d["y"], d["body"], d["neck"], d["stamina"], d["effort"], d["speed"], d["speed_dir"])
            view = d["view"]
            if _finite(nums) and type(view) is str and view in VIEW_WIDTHS:
                return cls(*map(float, nums), view)
        except KeyError:
            pass
        return cls(x=_num(d, "x", w), y=_num(d, "y", w), body=_num(d, "body", w), neck=_num(d, "neck", w),
                   stamina=_num(d, "stamina", w), effort=_num(d, "effort", w), speed=_num(d, "speed", w),
                   speed_dir=_num(d, "speed_dir", w), view=_str(d, "view", w, VIEW_WIDTHS))


@dataclass(slots=True)
class SeenBall:
    """The ball relative to the head: distance, direction and (optionally) their change."""

    dist: float
    dir: float
    dist_chg: float | None = None
    dir_chg: float | None = None

    def to_wire(self) -> dict:
        d = {"dist": self.dist, "dir": self.dir}
        if self.dist_chg is not None:
            d["dist_chg"] = self.dist_chg
        if self.dir_chg is not None:
            d["dir_chg"] = self.dir_chg
        return d

    @classmethod
    def from_wire(cls, d: dict) -> SeenBall:
        w = "sense.ball"
        _map(d, w)
        dist, dr, dc, dd = d.get("dist"), d.get("dir"), d.get("dist_chg"), d.get("dir_chg")
        if dist is not None and dr is not None and _finite((dist, dr)) and (dc is None or _finite((dc,))) \
                and (dd is None or _finite((dd,))):
            return cls(float(dist), float(dr), None if dc is None else float(dc), None if dd is None else float(dd))
        return cls(dist=_num(d, "dist", w), dir=_num(d, "dir", w),
                   dist_chg=_opt_num(d, "dist_chg", w), dir_chg=_opt_num(d, "dir_chg", w))


@dataclass(slots=True)
class SeenPlayer:
    """Another player relative to the head; identity may have faded with distance."""

    goalie: bool
    dist: float
    dir: float
    side: str | None = None
    unum: int | None = None
    body: float | None = None

    def to_wire(self) -> dict:
        d: dict[str, Any] = {"goalie": self.goalie, "dist": self.dist, "dir": self.dir}
        if self.side is not None:
            d["side"] = self.side
        if self.unum is not None:
            d["unum"] = self.unum
        if self.body is not None:
            d["body"] = self.body
        return d

    @classmethod
    def from_wire(cls, d: dict) -> SeenPlayer:
        w = "sense.players[]"
        _map(d, w)
        g, dist, dr = d.get("goalie", False), d.get("dist"), d.get("dir")
        side, unum, body = d.get("side"), d.get("unum"), d.get("body")
        if (g is True or g is False) and dist is not None and dr is not None and _finite((dist, dr)) \
                and (side is None or (type(side) is str and side in SIDES)) \
                and (unum is None or (type(unum) is int and abs(unum) <= _MAX_INT)) \
                and (body is None or _finite((body,))):
            return cls(g, float(dist), float(dr), side, unum, None if body is None else float(body))
        return cls(goalie=_bool(d, "goalie", w, False), dist=_num(d, "dist", w), dir=_num(d, "dir", w),
                   side=_opt_str(d, "side", w, SIDES), unum=_opt_int(d, "unum", w), body=_opt_num(d, "body", w))


@dataclass(slots=True)
class Heard:
    """One heard message: ``sender`` is a player id, ``"trainer"`` or ``"referee"`` (wire key ``from``)."""

    sender: str
    cycle: int
    msg: Any

    def to_wire(self) -> dict:
        return {"from": self.sender, "cycle": self.cycle, "msg": self.msg}

    @classmethod
    def from_wire(cls, d: dict) -> Heard:
        w = "sense.hear[]"
        _map(d, w)
        sender = _str(d, "from", w)
        msg = _req(d, "msg", w)
        if sender != "trainer" and not isinstance(msg, str):
            raise _Invalid("sense.hear[].msg must be a string for players and the referee")
        return cls(sender=sender, cycle=_int(d, "cycle", w), msg=msg)


@dataclass(slots=True)
class BallState:
    """Exact ball state in global coordinates (velocity after decay, as rcssserver reports it)."""

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0

    def to_wire(self) -> dict:
        return {"x": self.x, "y": self.y, "vx": self.vx, "vy": self.vy}

    @classmethod
    def from_wire(cls, d: dict, w: str = "ball") -> BallState:
        _map(d, w)
        try:
            nums = (d["x"], d["y"], d["vx"], d["vy"])
            if _finite(nums):
                return cls(*map(float, nums))
        except KeyError:
            pass
        return cls(x=_num(d, "x", w), y=_num(d, "y", w), vx=_num(d, "vx", w), vy=_num(d, "vy", w))


@dataclass(slots=True)
class PlayerState:
    """Exact state of one player in global coordinates."""

    id: str
    side: str
    unum: int
    role: str
    goalie: bool
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    body: float = 0.0
    neck: float = 0.0
    stamina: float = 8000.0

    def to_wire(self) -> dict:
        return {"id": self.id, "side": self.side, "unum": self.unum, "role": self.role, "goalie": self.goalie,
                "x": self.x, "y": self.y, "vx": self.vx, "vy": self.vy, "body": self.body, "neck": self.neck,
                "stamina": self.stamina}

    @classmethod
    def from_wire(cls, d: dict, w: str = "players[]") -> PlayerState:
        _map(d, w)
        try:
            pid, side, unum, role, g = d["id"], d["side"], d["unum"], d["role"], d.get("goalie", False)
            nums = (d["x"], d["y"], d["vx"], d["vy"], d["body"], d["neck"], d["stamina"])
            if type(pid) is str and type(side) is str and side in SIDES and type(unum) is int \
                    and abs(unum) <= _MAX_INT and type(role) is str and (g is True or g is False) and _finite(nums):
                return cls(pid, side, unum, role, g, *map(float, nums))
        except KeyError:
            pass
        return cls(id=_str(d, "id", w), side=_str(d, "side", w, SIDES), unum=_int(d, "unum", w),
                   role=_str(d, "role", w), goalie=_bool(d, "goalie", w, False), x=_num(d, "x", w),
                   y=_num(d, "y", w), vx=_num(d, "vx", w), vy=_num(d, "vy", w), body=_num(d, "body", w),
                   neck=_num(d, "neck", w), stamina=_num(d, "stamina", w))


@dataclass(slots=True)
class FullState:
    """Extension: exact state carried in ``sense["full"]`` when the server runs with ``fullstate``."""

    ball: BallState
    players: list[PlayerState] = field(default_factory=list)

    def to_wire(self) -> dict:
        return {"ball": self.ball.to_wire(), "players": [p.to_wire() for p in self.players]}

    @classmethod
    def from_wire(cls, d: dict) -> FullState:
        _map(d, "sense.full")
        return cls(ball=BallState.from_wire(_req(d, "ball", "sense.full"), "sense.full.ball"),
                   players=[PlayerState.from_wire(p, "sense.full.players[]")
                            for p in _list(d, "players", "sense.full", [])])


@dataclass(slots=True)
class Sense:
    """One perception per cycle on ``fk/{run}/player/{id}/sense`` (``me`` is the wire field ``self``)."""

    cycle: int
    mode: str
    me: SelfState
    ball: SeenBall | None = None
    players: list[SeenPlayer] = field(default_factory=list)
    hear: list[Heard] = field(default_factory=list)
    full: FullState | None = None

    def to_wire(self) -> dict:
        d: dict[str, Any] = {"cycle": self.cycle, "mode": self.mode, "self": self.me.to_wire(),
                             "players": [p.to_wire() for p in self.players],
                             "hear": [h.to_wire() for h in self.hear]}
        if self.ball is not None:
            d["ball"] = self.ball.to_wire()
        if self.full is not None:
            d["full"] = self.full.to_wire()
        return d

    @classmethod
    def from_wire(cls, d: dict) -> Sense:
        w = "sense"
        ball = d.get("ball")
        full = d.get("full")
        return cls(cycle=_int(d, "cycle", w), mode=_str(d, "mode", w), me=SelfState.from_wire(_req(d, "self", w)),
                   ball=None if ball is None else SeenBall.from_wire(ball),
                   players=[SeenPlayer.from_wire(p) for p in _list(d, "players", w, [])],
                   hear=[Heard.from_wire(h) for h in _list(d, "hear", w, [])],
                   full=None if full is None else FullState.from_wire(full))


# --------------------------------------------------------------------------------------
# Player commands and errors
# --------------------------------------------------------------------------------------
def _body_command(v: Any) -> list:
    if not isinstance(v, (list, tuple)) or not v:
        raise _Invalid("cmd.body must be a non-empty list [name, args...]")
    name = v[0]
    if not isinstance(name, str) or name not in BODY_COMMANDS:
        raise _Invalid(f"cmd.body: unknown command {str(name)[:20]!r}")
    lo, hi = BODY_COMMANDS[name]
    args = v[1:]
    if not lo <= len(args) <= hi:
        raise _Invalid(f"cmd.body: {name} takes {lo}..{hi} arguments, got {len(args)}")
    return [name, *(_num_value(a, "cmd.body", name) for a in args)]


@dataclass(slots=True)
class PlayerCmd:
    """A player's commands for one cycle; all parts optional (an empty cmd means "done")."""

    cycle: int
    body: list | None = None
    neck: float | None = None
    view: str | None = None
    say: str | None = None

    def to_wire(self) -> dict:
        d: dict[str, Any] = {"cycle": self.cycle}
        if self.body is not None:
            d["body"] = list(self.body)
        if self.neck is not None:
            d["neck"] = self.neck
        if self.view is not None:
            d["view"] = self.view
        if self.say is not None:
            d["say"] = self.say
        return d

    @classmethod
    def from_wire(cls, d: dict) -> PlayerCmd:
        w = "cmd"
        body = d.get("body")
        say = d.get("say")
        if say is not None and not isinstance(say, str):
            raise _Invalid("cmd.say must be a string")
        return cls(cycle=_int(d, "cycle", w), body=None if body is None else _body_command(body),
                   neck=_opt_num(d, "neck", w), view=_opt_str(d, "view", w, VIEW_WIDTHS), say=say)


@dataclass(slots=True)
class ErrorMsg:
    """Extension (fields of the ``error`` key): why a command of ``cycle`` was refused."""

    cycle: int
    command: str
    reason: str

    def to_wire(self) -> dict:
        return {"cycle": self.cycle, "command": self.command, "reason": self.reason}

    @classmethod
    def from_wire(cls, d: dict) -> ErrorMsg:
        w = "error"
        return cls(cycle=_int(d, "cycle", w), command=_str(d, "command", w), reason=_str(d, "reason", w))


# --------------------------------------------------------------------------------------
# Trainer messages
# --------------------------------------------------------------------------------------
@dataclass(slots=True)
class Event:
    """Something that happened during the step into a cycle."""

    type: str
    cycle: int
    by: str | None = None

    def to_wire(self) -> dict:
        d: dict[str, Any] = {"type": self.type, "cycle": self.cycle}
        if self.by is not None:
            d["by"] = self.by
        return d

    @classmethod
    def from_wire(cls, d: dict) -> Event:
        w = "look.events[]"
        _map(d, w)
        return cls(type=_str(d, "type", w, EVENT_TYPES), cycle=_int(d, "cycle", w), by=_opt_str(d, "by", w))


@dataclass(slots=True)
class Look:
    """The whole true state, every cycle, on ``fk/{run}/trainer/look`` (and the monitor key)."""

    cycle: int
    mode: str
    score: dict[str, int]
    ball: BallState
    players: list[PlayerState] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)

    def to_wire(self) -> dict:
        return {"cycle": self.cycle, "mode": self.mode, "score": dict(self.score), "ball": self.ball.to_wire(),
                "players": [p.to_wire() for p in self.players], "events": [e.to_wire() for e in self.events]}

    @classmethod
    def from_wire(cls, d: dict) -> Look:
        w = "look"
        score = _map(_req(d, "score", w), "look.score")
        return cls(cycle=_int(d, "cycle", w), mode=_str(d, "mode", w),
                   score={"l": _int(score, "l", "look.score"), "r": _int(score, "r", "look.score")},
                   ball=BallState.from_wire(_req(d, "ball", w), "look.ball"),
                   players=[PlayerState.from_wire(p, "look.players[]") for p in _list(d, "players", w, [])],
                   events=[Event.from_wire(e) for e in _list(d, "events", w, [])])


def _trainer_command(v: Any) -> list:
    if not isinstance(v, (list, tuple)) or not v or not isinstance(v[0], str):
        raise _Invalid("trainer cmd must be a list [name, args...]")
    name, args = v[0], list(v[1:])
    if name == "move":
        if not 3 <= len(args) <= 6:
            raise _Invalid("trainer move takes [id|'ball', x, y, body?, vx?, vy?]")
        target = args[0]
        if not isinstance(target, str) or not (target == "ball" or _PLAYER_ID.match(target)):
            raise _Invalid(f"trainer move: bad target {str(target)[:20]!r}")
        return ["move", target, *(_num_value(a, "trainer move") if a is not None else None for a in args[1:])]
    if name == "change_mode":
        if len(args) != 1 or not isinstance(args[0], str) or args[0] not in PLAY_MODES:
            raise _Invalid(f"trainer change_mode: unknown mode {str(args[:1])[:40]}")
        return ["change_mode", args[0]]
    if name == "recover":
        if args:
            raise _Invalid("trainer recover takes no arguments")
        return ["recover"]
    if name == "say":
        if len(args) != 1:
            raise _Invalid("trainer say takes exactly one value")
        return ["say", args[0]]
    raise _Invalid(f"unknown trainer command {name[:20]!r}")


@dataclass(slots=True)
class TrainerCmd:
    """The trainer's commands for one cycle."""

    cycle: int
    cmds: list[list] = field(default_factory=list)

    def to_wire(self) -> dict:
        return {"cycle": self.cycle, "cmds": [list(c) for c in self.cmds]}

    @classmethod
    def from_wire(cls, d: dict) -> TrainerCmd:
        w = "trainer cmd"
        return cls(cycle=_int(d, "cycle", w), cmds=[_trainer_command(c) for c in _list(d, "cmds", w, [])])


# --------------------------------------------------------------------------------------
# The codec
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class DecodeError:
    """Why a payload was not a valid message.  Falsy, so ``if not msg:`` catches it."""

    reason: str

    def __bool__(self) -> bool:
        return False


MESSAGE_TYPES = (InitRequest, InitReply, StatusReply, Sense, PlayerCmd, ErrorMsg, Look, TrainerCmd)
T = TypeVar("T")


def encode(msg: Any) -> bytes:
    """Pack a message dataclass (or a plain dict) as msgpack bytes."""
    wire = msg if isinstance(msg, dict) else msg.to_wire()
    return msgpack.packb(wire, use_bin_type=True)


def unpack_map(data: bytes | bytearray | memoryview) -> dict | DecodeError:
    """Unpack untrusted bytes into a dict with string keys, or a DecodeError."""
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises ValueError subclasses, TypeError, StackError, ...
        return DecodeError(f"not msgpack: {type(exc).__name__}")
    if not isinstance(obj, dict):
        return DecodeError(f"payload must be a map, got {type(obj).__name__}")
    return obj


def decode(data: bytes | bytearray | memoryview, kind: type[T]) -> T | DecodeError:
    """Decode untrusted bytes as a message of class ``kind``; never raises.

    A sense or a look in the server's own byte layout is read by :func:`_sense_layout` /
    :func:`_look_layout`; any other bytes (and every malformed payload) by msgpack and ``from_wire``."""
    layout = _LAYOUTS.get(kind)
    if layout is not None:
        msg = layout(data if type(data) is bytes else bytes(data))
        if msg is not None:
            return msg
    return _decode_wire(data, kind)


def _decode_wire(data: bytes | bytearray | memoryview, kind: type[T]) -> T | DecodeError:
    """:func:`decode` by msgpack and ``kind.from_wire`` alone (the general path)."""
    obj = unpack_map(data)
    if isinstance(obj, DecodeError):
        return obj
    try:
        return kind.from_wire(obj)  # type: ignore[attr-defined]
    except _Invalid as exc:
        return DecodeError(str(exc))
    except Exception as exc:  # defensive: a validator bug must not kill a receive loop
        return DecodeError(f"invalid {kind.__name__}: {type(exc).__name__}")


# --------------------------------------------------------------------------------------
# The fast path: a sense or a look in the exact byte layout of the server's encoders
# --------------------------------------------------------------------------------------
# sim_server/wire.py's SenseEncoder and LookEncoder pack known keys in a fixed order, every float as a
# float64.  _sense_layout and _look_layout check the whole payload against that layout with one regex
# (each map's header and key sequence, each value's msgpack type, the end of the payload), read the
# floats with struct, and build the same dataclasses as msgpack + from_wire would, with the same checks:
# every value's type and range, every number finite, every string one from_wire accepts.  They give None
# for any other bytes, malformed payloads included, which then take the general path: its result and
# its error reasons are the codec's.  tests/common/test_layout.py checks both paths agree on the
# server's payloads and on every one-byte mutation of them.
def _key(k: str) -> bytes:
    """A short string as msgpack packs it (fixstr)."""
    b = k.encode()
    return bytes([0xA0 | len(b)]) + b


def _rx(*parts: bytes | str) -> bytes:
    """A regex of literal keys (a str: its packed bytes) and regex parts (bytes)."""
    return b"".join(re.escape(_key(p)) if isinstance(p, str) else p for p in parts)


def _rx_floats(keys: tuple[str, ...]) -> bytes:
    """The regex of ``key: float64`` pairs as msgpack packs them."""
    return _rx(*(x for k in keys for x in (k, rb"\xcb.{8}")))


def _pad_struct(skip: int, keys: tuple[str, ...]) -> struct.Struct:
    """A Struct reading the doubles of :func:`_rx_floats` ``keys`` after ``skip`` bytes, skipping the keys."""
    return struct.Struct(f">{skip}x" + "".join(f"{len(_key(k)) + 1}xd" for k in keys))


def _no_groups(rx: bytes) -> bytes:
    return re.sub(rb"\((?!\?)", b"(?:", rx)


_SELF_KEYS = ("x", "y", "body", "neck", "stamina", "effort", "speed", "speed_dir")
_BALL_KEYS = ("x", "y", "vx", "vy")
_PLAYER_KEYS = ("x", "y", "vx", "vy", "body", "neck", "stamina")
#: an integer of up to 32 bits (within _MAX_INT); a short string (fixstr) of printable ASCII, whose length
#: the regex does not check (:func:`_str_of` does; every key after a string starts with a byte >= 0xa0)
_RX_INT = rb"(?:[\x00-\x7f\xe0-\xff]|[\xcc\xd0].|[\xcd\xd1].{2}|[\xce\xd2].{4})"
_RX_STR = rb"[\xa0-\xbf][\x20-\x7e]{0,31}"
#: one seen player (groups: header, goalie, dist, dir, side, unum, body)
_RX_SEEN = _rx(rb"([\x83\x84\x86])", "goalie", rb"([\xc2\xc3])", "dist", rb"\xcb(.{8})", "dir", b"(", _RX_INT, b")",
               b"(?:", "side", rb"\xa1([lr])(?:", "unum", b"(", _RX_INT, b")", "body", b"(", _RX_INT, b"))?)?")
_SEEN_RE = re.compile(_RX_SEEN, re.S)
#: SenseEncoder's layout without ``full`` (groups: map header, cycle, mode, view, the players' array header,
#: the seen players, the ball's map header, dist, dir, dist_chg, dir_chg, the hear list); self's floats
#: follow the mode
_SENSE_RE = re.compile(_rx(
    rb"([\x85\x86])", "cycle", b"(", _RX_INT, b")", "mode", b"(", _RX_STR, b")", "self", b"\x89",
    _rx_floats(_SELF_KEYS), "view", b"(", _RX_STR, b")", "players", rb"([\x90-\x9f])((?:", _no_groups(_RX_SEEN),
    b")*)(?:", "ball", rb"([\x82\x84])", "dist", rb"\xcb(.{8})", "dir", b"(", _RX_INT, b")(?:", "dist_chg",
    rb"\xcb(.{8})", "dir_chg", rb"\xcb(.{8}))?)?", "hear", b"(.+)"), re.S)
_SELF_PAD = _pad_struct(6, _SELF_KEYS)   # after the mode: "self" and the map header
#: one look player (groups: the static part id, side, unum, role, goalie; the floats)
_RX_PLAYER = _rx(b"(\x8c", "id", _RX_STR, "side", rb"\xa1[lr]", "unum", _RX_INT, "role", _RX_STR, "goalie",
                 rb"[\xc2\xc3])(", _rx_floats(_PLAYER_KEYS), b")")
_PLAYER_RE = re.compile(_RX_PLAYER, re.S)
_PLAYER_PAD = _pad_struct(0, _PLAYER_KEYS)
#: LookEncoder's layout (groups: cycle, mode, score l, score r, the players' array header, the players, the
#: events list); the ball's floats follow score r
#: (the players are checked by _PLAYER_RE, and their bytes to be exactly the players: then "events" there is the
#: key, not bytes inside a float)
_LOOK_RE = re.compile(_rx(
    b"\x86", "cycle", b"(", _RX_INT, b")", "mode", b"(", _RX_STR, b")", "score", b"\x82", "l", b"(", _RX_INT, b")",
    "r", b"(", _RX_INT, b")", "ball", b"\x84", _rx_floats(_BALL_KEYS), "players", rb"([\x90-\x9f])(.*)", "events",
    b"(.+)"), re.S)
_BALL_PAD = _pad_struct(6, _BALL_KEYS)   # after score r: "ball" and the map header
_double = struct.Struct(">d").unpack
_INTS = {0xCC: struct.Struct(">B"), 0xCD: struct.Struct(">H"), 0xCE: struct.Struct(">I"),
         0xD0: struct.Struct(">b"), 0xD1: struct.Struct(">h"), 0xD2: struct.Struct(">i")}
#: the msgpack bytes of the small integers (a seen object's dir, body, unum; the score; early cycles)
_SMALL_INT = {msgpack.packb(v): v for v in range(-1024, 1024)}
_STR_OF = {_key(v): v for v in PLAY_MODES}
_VIEW_OF = {_key(v): v for v in VIEW_WIDTHS}
_SIDE_OF = {s.encode(): s for s in SIDES}
_unpackb = msgpack.unpackb


def _int_of(b: bytes) -> int:
    """The value of one msgpack integer's bytes (as _RX_INT matches them)."""
    v = _SMALL_INT.get(b)
    if v is None:
        c = b[0]
        v = c - 0x100 if c >= 0xE0 else _INTS[c].unpack_from(b, 1)[0]
    return v


def _str_of(b: bytes) -> str:
    """The string of one fixstr's bytes as _RX_STR matches them; ValueError when its length is not the
    header's (then the bytes are not the layout)."""
    v = _STR_OF.get(b)
    if v is None:
        if len(b) != b[0] - 0x9F:
            raise ValueError("not a fixstr")
        v = b[1:].decode("ascii")
    return v


def _last_list(b: bytes, cls: type) -> list:
    """The payload's last value, ``b`` (hear, events): a list of ``cls`` maps; ValueError if not a list or
    anything follows it."""
    if b == b"\x90":
        return []
    v = _unpackb(b, raw=False, strict_map_key=True)   # ExtraData if anything follows
    if type(v) is not list:
        raise ValueError("not a list")
    return [cls.from_wire(x) for x in v]


def _sense_layout(data: bytes) -> Sense | None:
    """``decode(data, Sense)`` for SenseEncoder's layout without ``full``; None for any other bytes."""
    try:
        m = _SENSE_RE.fullmatch(data)
        if m is None:
            return None
        n, cb, mode, view, count, seen, bh, bd, bdir, bdc, bdd, hear = m.groups()
        if n != (b"\x85" if bh is None else b"\x86"):   # 5 keys, 6 with the ball (more: ``full``)
            return None
        me = _SELF_PAD.unpack_from(data, m.end(3))
        s = sum(me)
        if s - s != 0.0:   # inf - inf and nan - nan are nan: some float is not finite
            return None
        small, side_of = _SMALL_INT, _SIDE_OF
        players = []
        # findall splits the seen players as the regex above matched them, back to back: an entry's optional
        # parts start with the key "side" or "unum", which is neither the next entry's header (0x83-0x86)
        # nor the key "ball" or "hear" after the last one, so no shorter entry could have matched instead
        for h, g, d8, dr, side, unum, body in _SEEN_RE.findall(seen):
            dist = _double(d8)[0]
            if dist - dist != 0.0:
                return None
            if h == b"\x86":
                if not body:
                    return None
                players.append(SeenPlayer(g == b"\xc3", dist, float(small[dr]), side_of[side], small[unum],
                                          float(small[body])))
            elif h == b"\x84":
                if not side or unum:
                    return None
                players.append(SeenPlayer(g == b"\xc3", dist, float(small[dr]), side_of[side]))
            elif side:
                return None
            else:
                players.append(SeenPlayer(g == b"\xc3", dist, float(small[dr])))
        if len(players) != count[0] - 0x90:
            return None
        ball = None
        if bh is not None:
            dist = _double(bd)[0]
            if dist - dist != 0.0 or (bh == b"\x84") != (bdc is not None):
                return None
            if bdc is None:
                ball = SeenBall(dist, float(small[bdir]))
            else:
                dc, dd = _double(bdc)[0], _double(bdd)[0]
                if dc - dc != 0.0 or dd - dd != 0.0:
                    return None
                ball = SeenBall(dist, float(small[bdir]), dc, dd)
        return Sense(_int_of(cb), _str_of(mode), SelfState(*me, _VIEW_OF[view]), ball, players,
                     _last_list(hear, Heard))
    except Exception:   # not the layout (or malformed): the general path decides
        return None


#: a look player's static part (id, side, unum, role, goalie) by its bytes: they change only on a rejoin
_static_of: dict[bytes, tuple] = {}


def _player_static(b: bytes) -> tuple:
    """The static fields of a look player's bytes (as _RX_PLAYER's first group matches them)."""
    v = _static_of.get(b)
    if v is None:
        j = b.index(b"\xa4side")   # after the id: printable ASCII, no 0xa4
        pid = _str_of(b[4:j])   # after the map header and "id"
        side = _SIDE_OF[b[j + 6:j + 7]]
        k = b.index(b"\xa4role", j + 12)   # after unum's integer (the key cannot overlap itself)
        unum = _int_of(b[j + 12:k])
        role = _str_of(b[k + 5:-8])   # up to "goalie" and its value
        v = (pid, side, unum, role, b[-1] == 0xC3)
        if len(_static_of) > 256:
            _static_of.clear()
        _static_of[b] = v
    return v


def _look_layout(data: bytes) -> Look | None:
    """``decode(data, Look)`` for LookEncoder's layout; None for any other bytes."""
    try:
        m = _LOOK_RE.fullmatch(data)
        if m is None:
            return None
        cb, mode, sl, sr, count, pls, events = m.groups()
        ball = _BALL_PAD.unpack_from(data, m.end(4))
        s = sum(ball)
        if s - s != 0.0:
            return None
        players = []
        size = 0
        for sb, fb in _PLAYER_RE.findall(pls):
            f = _PLAYER_PAD.unpack(fb)
            s = sum(f)
            if s - s != 0.0:
                return None
            players.append(PlayerState(*_player_static(sb), *f))
            size += len(sb) + len(fb)
        if len(players) != count[0] - 0x90 or size != len(pls):   # exactly the players, no bytes between
            return None
        return Look(_int_of(cb), _str_of(mode), {"l": _int_of(sl), "r": _int_of(sr)}, BallState(*ball), players,
                    _last_list(events, Event))
    except Exception:   # not the layout (or malformed): the general path decides
        return None


_LAYOUTS: dict[type, Any] = {Sense: _sense_layout, Look: _look_layout}
