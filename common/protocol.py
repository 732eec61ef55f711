"""The wire messages of PROTOCOL.md (version 1) and the one msgpack codec.

Every payload is a msgpack map with string keys.  Each message is a small typed dataclass with
``to_wire()`` (a plain dict ready for msgpack) and ``from_wire(dict)`` (validating).  The codec
functions :func:`encode` and :func:`decode` are the only place that calls msgpack.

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
# float64.  _sense_layout and _look_layout read those bytes directly (struct over the fixed runs of
# ``key, 0xcb, double``) and build the same dataclasses as msgpack + from_wire would, with the same
# checks: every value's type and range, every number finite, every string one from_wire accepts.  They
# accept only bytes that are that layout exactly (each map's header and key sequence, the end of the
# payload) and give None for anything else, malformed payloads included, which then take the general
# path: its result and its error reasons are the codec's.  tests/common/test_layout.py checks both paths
# agree on the server's payloads and on mutations of them.
class _NotLayout(Exception):
    pass


def _key(k: str) -> bytes:
    """A short key as msgpack packs it (fixstr)."""
    b = k.encode()
    return bytes([0xA0 | len(b)]) + b


def _floats_struct(keys: tuple[str, ...]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    """A Struct reading ``key: float64`` pairs as msgpack packs them, and the key fields it must find."""
    fields = tuple(_key(k) + b"\xcb" for k in keys)
    return struct.Struct(">" + "".join(f"{len(f)}sd" for f in fields)), fields


_SELF_S, _SELF_K = _floats_struct(("x", "y", "body", "neck", "stamina", "effort", "speed", "speed_dir"))
_BALL_S, _BALL_K = _floats_struct(("x", "y", "vx", "vy"))
_PLAYER_S, _PLAYER_K = _floats_struct(("x", "y", "vx", "vy", "body", "neck", "stamina"))
#: a seen player's header byte, then goalie (key, bool byte), dist (key with 0xcb, double) and dir's key
_SEEN_S = struct.Struct(">B7sB6sd4s")
_SEEN_K = (_key("goalie"), _key("dist") + b"\xcb", _key("dir"))
#: the ball's header byte, dist (key with 0xcb, double) and dir's key
_SEEN_BALL_S = struct.Struct(">B6sd4s")
_BALL_CHG_S, _BALL_CHG_K = _floats_struct(("dist_chg", "dir_chg"))
_DOUBLE = struct.Struct(">d")
_INTS = {0xCC: struct.Struct(">B"), 0xCD: struct.Struct(">H"), 0xCE: struct.Struct(">I"),
         0xD0: struct.Struct(">b"), 0xD1: struct.Struct(">h"), 0xD2: struct.Struct(">i")}
_SIDE_OF = {ord(s): s for s in SIDES}
_BOOL_OF = {0xC2: False, 0xC3: True}
_K_CYCLE, _K_MODE, _K_SELF, _K_VIEW = _key("cycle"), _key("mode"), _key("self") + b"\x89", _key("view")
_K_PLAYERS, _K_BALL, _K_HEAR = _key("players"), _key("ball"), _key("hear")
_K_SIDE, _K_UNUM, _K_BODY = _key("side") + b"\xa1", _key("unum"), _key("body")
_K_SCORE, _K_R, _K_EVENTS = _key("score") + b"\x82" + _key("l"), _key("r"), _key("events")
_K_LOOK_BALL, _K_STATIC = _key("ball") + b"\x84", (b"\x8c" + _key("id"), _key("side"), _key("unum"),
                                                   _key("role"), _key("goalie"))
_unpackb = msgpack.unpackb


def _int_at(data: bytes, i: int) -> tuple[int, int]:
    """The msgpack integer at ``i`` (up to 32 bits: within _MAX_INT) and the offset after it."""
    c = data[i]
    if c < 0x80:
        return c, i + 1
    if c >= 0xE0:
        return c - 0x100, i + 1
    s = _INTS.get(c)
    if s is None:
        raise _NotLayout
    return s.unpack_from(data, i + 1)[0], i + 1 + s.size


def _fixstr_at(data: bytes, i: int) -> tuple[str, int]:
    """The short (fixstr) UTF-8 string at ``i`` and the offset after it."""
    n = data[i] - 0xA0
    if not 0 <= n < 32 or len(data) < i + 1 + n:
        raise _NotLayout
    return data[i + 1:i + 1 + n].decode("utf-8"), i + 1 + n   # strict, as msgpack's raw=False


def _rest(data: bytes, i: int, cls: type) -> list:
    """The last value of the payload, from ``i`` to its end: a list of ``cls`` maps (hear, events)."""
    if data[i] == 0x90 and len(data) == i + 1:
        return []
    v = _unpackb(data[i:], raw=False, strict_map_key=True)   # ExtraData if anything follows
    if type(v) is not list:
        raise _NotLayout
    return [cls.from_wire(x) for x in v]


def _sense_layout(data: bytes) -> Sense | None:
    """``decode(data, Sense)`` for SenseEncoder's layout without ``full``; None for any other bytes."""
    try:
        n = data[0]
        if (n != 0x85 and n != 0x86) or not data.startswith(_K_CYCLE, 1):
            return None
        cycle, i = _int_at(data, 7)
        if not data.startswith(_K_MODE, i):
            return None
        mode, i = _fixstr_at(data, i + 5)
        if not data.startswith(_K_SELF, i):
            return None
        v = _SELF_S.unpack_from(data, i + 6)
        f = v[1::2]
        s = sum(f)
        i += 6 + _SELF_S.size
        if v[0::2] != _SELF_K or s - s != 0.0 or not data.startswith(_K_VIEW, i):
            return None
        view, i = _fixstr_at(data, i + 5)
        if view not in VIEW_WIDTHS or not data.startswith(_K_PLAYERS, i):
            return None
        c = data[i + 8] - 0x90
        if not 0 <= c < 16:
            return None
        i += 9
        players = []
        for _ in range(c):
            h, kg, g, kd, dist, kr = _SEEN_S.unpack_from(data, i)
            goalie = _BOOL_OF[g]
            if (kg, kd, kr) != _SEEN_K or dist - dist != 0.0:
                return None
            dr, i = _int_at(data, i + _SEEN_S.size)
            if h == 0x83:
                players.append(SeenPlayer(goalie, dist, float(dr)))
                continue
            if not data.startswith(_K_SIDE, i):
                return None
            side = _SIDE_OF[data[i + 6]]
            i += 7
            if h == 0x84:
                players.append(SeenPlayer(goalie, dist, float(dr), side))
                continue
            if h != 0x86 or not data.startswith(_K_UNUM, i):
                return None
            unum, i = _int_at(data, i + 5)
            if not data.startswith(_K_BODY, i):
                return None
            body, i = _int_at(data, i + 5)
            players.append(SeenPlayer(goalie, dist, float(dr), side, unum, float(body)))
        ball = None
        if data.startswith(_K_BALL, i):
            if n != 0x86:
                return None
            h, kd, dist, kr = _SEEN_BALL_S.unpack_from(data, i + 5)
            if (kd, kr) != _SEEN_K[1:] or dist - dist != 0.0:
                return None
            dr, i = _int_at(data, i + 5 + _SEEN_BALL_S.size)
            if h == 0x82:
                ball = SeenBall(dist, float(dr))
            elif h == 0x84:
                kc, dc, kt, dt = _BALL_CHG_S.unpack_from(data, i)
                if (kc, kt) != _BALL_CHG_K or dc - dc != 0.0 or dt - dt != 0.0:
                    return None
                ball = SeenBall(dist, float(dr), dc, dt)
                i += _BALL_CHG_S.size
            else:
                return None
        elif n != 0x85:
            return None
        if not data.startswith(_K_HEAR, i):
            return None
        return Sense(cycle, mode, SelfState(*f, view), ball, players, _rest(data, i + 5, Heard))
    except Exception:   # not the layout (or malformed): the general path decides
        return None


#: per position in a look's players: the bytes of the last static part seen there and its fields
_look_static: dict[int, tuple[bytes, tuple]] = {}


def _player_static(data: bytes, i: int) -> tuple[tuple, int]:
    """A look player's static fields (id, side, unum, role, goalie) as LookEncoder packs them, checked
    as PlayerState.from_wire checks them, and the offset after them."""
    k_id, k_side, k_unum, k_role, k_goalie = _K_STATIC
    if not data.startswith(k_id, i):
        raise _NotLayout
    pid, i = _fixstr_at(data, i + len(k_id))
    if not data.startswith(k_side, i):
        raise _NotLayout
    side, i = _fixstr_at(data, i + 5)
    if side not in SIDES or not data.startswith(k_unum, i):
        raise _NotLayout
    unum, i = _int_at(data, i + 5)
    if not data.startswith(k_role, i):
        raise _NotLayout
    role, i = _fixstr_at(data, i + 5)
    if not data.startswith(k_goalie, i):
        raise _NotLayout
    return (pid, side, unum, role, _BOOL_OF[data[i + 7]]), i + 8


def _look_layout(data: bytes) -> Look | None:
    """``decode(data, Look)`` for LookEncoder's layout; None for any other bytes."""
    try:
        if data[0] != 0x86 or not data.startswith(_K_CYCLE, 1):
            return None
        cycle, i = _int_at(data, 7)
        if not data.startswith(_K_MODE, i):
            return None
        mode, i = _fixstr_at(data, i + 5)
        if not data.startswith(_K_SCORE, i):
            return None
        sl, i = _int_at(data, i + 9)
        if not data.startswith(_K_R, i):
            return None
        sr, i = _int_at(data, i + 2)
        if not data.startswith(_K_LOOK_BALL, i):
            return None
        v = _BALL_S.unpack_from(data, i + 6)
        f = v[1::2]
        s = sum(f)
        if v[0::2] != _BALL_K or s - s != 0.0:
            return None
        i += 6 + _BALL_S.size
        if not data.startswith(_K_PLAYERS, i):
            return None
        c = data[i + 8] - 0x90
        if not 0 <= c < 16:
            return None
        i += 9
        players = []
        for k in range(c):
            cached = _look_static.get(k)
            if cached is not None and data.startswith(cached[0], i):
                static = cached[1]
                i += len(cached[0])
            else:
                static, j = _player_static(data, i)
                _look_static[k] = (data[i:j], static)
                i = j
            v = _PLAYER_S.unpack_from(data, i)
            pf = v[1::2]
            s = sum(pf)
            if v[0::2] != _PLAYER_K or s - s != 0.0:
                return None
            players.append(PlayerState(*static, *pf))
            i += _PLAYER_S.size
        if not data.startswith(_K_EVENTS, i):
            return None
        return Look(cycle, mode, {"l": sl, "r": sr}, BallState(*f), players, _rest(data, i + 7, Event))
    except Exception:   # not the layout (or malformed): the general path decides
        return None


_LAYOUTS: dict[type, Any] = {Sense: _sense_layout, Look: _look_layout}
