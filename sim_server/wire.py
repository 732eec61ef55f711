"""The server's hot-path codec: cmd decoding with a fast path, and one reusable msgpack packer.

:func:`decode_player_cmd` and :func:`decode_trainer_cmd` give exactly what
``common.protocol.decode(data, PlayerCmd)`` / ``decode(data, TrainerCmd)`` give, for every payload:
the fast path only handles payloads it can check completely with a few type tests (a cmd with a
``cycle`` and any of ``body``, ``neck``, ``view``, ``say`` of the right types; a trainer cmd with no
commands) and builds the same dataclass; anything else (including every payload that is refused)
goes through common.protocol, so the accept/reject behaviour and the error reasons are the codec's
own.  tests/sim/test_wire.py feeds the same payloads through both.

Why: decoding the 5 cmds of a cycle through the dataclass validators costs ~2 us each, the fast
path ~0.6 us, and it runs in the subscriber callbacks on the lockstep's critical path.
"""

from __future__ import annotations

import struct

import msgpack

from common.protocol import BODY_COMMANDS, VIEW_WIDTHS, DecodeError, PlayerCmd, TrainerCmd, decode

_MAX_INT = 2**53  # common.protocol._MAX_INT
#: body command name -> (min, max) length of the whole list (name included)
_BODY_LEN = {name: (lo + 1, hi + 1) for name, (lo, hi) in BODY_COMMANDS.items()}
_unpackb = msgpack.unpackb


def _arg(a: object) -> float | None:
    """A numeric argument as the codec converts it, or None when the fast path must not decide."""
    t = type(a)
    if t is float:
        return a if a - a == 0.0 else None  # inf - inf and nan - nan are nan: not finite
    if t is int:
        return float(a) if -_MAX_INT <= a <= _MAX_INT else None
    return None


def _fast_player_cmd(obj: object) -> PlayerCmd | None:
    if type(obj) is not dict:
        return None
    cycle = obj.get("cycle")
    if type(cycle) is not int or not -_MAX_INT <= cycle <= _MAX_INT:
        return None
    if len(obj) == 1:   # {"cycle": c}: "done", the most frequent cmd
        return PlayerCmd(cycle)
    body = obj.get("body")
    if body is not None:
        if type(body) is not list or not body:
            return None
        name = body[0]
        bounds = _BODY_LEN.get(name) if type(name) is str else None
        if bounds is None or not bounds[0] <= len(body) <= bounds[1]:
            return None
        out = [name]
        for a in body[1:]:
            if type(a) is not float or a - a != 0.0:   # _arg, but for its usual case (a finite float)
                a = _arg(a)
                if a is None:
                    return None
            out.append(a)
        body = out
    neck = obj.get("neck")
    if neck is not None and (type(neck) is not float or neck - neck != 0.0):
        neck = _arg(neck)
        if neck is None:
            return None
    view = obj.get("view")
    if view is not None and (type(view) is not str or view not in VIEW_WIDTHS):
        return None
    say = obj.get("say")
    if say is not None and type(say) is not str:
        return None
    return PlayerCmd(cycle, body, neck, view, say)


def decode_player_cmd(data: bytes) -> PlayerCmd | DecodeError:
    """``common.protocol.decode(data, PlayerCmd)``, faster for the usual shapes."""
    try:
        obj = _unpackb(data, raw=False, strict_map_key=True)
    except Exception:
        obj = None
    cmd = _fast_player_cmd(obj)
    return cmd if cmd is not None else decode(data, PlayerCmd)


def decode_trainer_cmd(data: bytes) -> TrainerCmd | DecodeError:
    """``common.protocol.decode(data, TrainerCmd)``, faster for a cmd without commands."""
    try:
        obj = _unpackb(data, raw=False, strict_map_key=True)
    except Exception:
        obj = None
    if type(obj) is dict:
        cycle = obj.get("cycle")
        cmds = obj.get("cmds")
        if (type(cycle) is int and -_MAX_INT <= cycle <= _MAX_INT
                and (cmds is None or (type(cmds) is list and not cmds))):
            return TrainerCmd(cycle, [])
    return decode(data, TrainerCmd)


def packer() -> msgpack.Packer:
    """A packer whose ``pack`` gives the bytes of ``common.protocol.encode`` (use_bin_type, one per
    thread: a Packer is not thread-safe)."""
    return msgpack.Packer(use_bin_type=True)


# ---- the look's bytes without building the look ---------------------------------------------
_F = float
_BALL_KEYS = ("x", "y", "vx", "vy")
_PLAYER_STATIC = ("id", "side", "unum", "role", "goalie")
_PLAYER_FLOATS = ("x", "y", "vx", "vy", "body", "neck", "stamina")


def _float_struct(pack, keys: tuple[str, ...]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    """A Struct that writes ``key: float64`` pairs as msgpack does (the key's bytes and the 0xcb
    marker as one ``s`` field, then the big-endian double), and those key fields."""
    fields = tuple(pack(k) + b"\xcb" for k in keys)
    return struct.Struct(">" + "".join(f"{len(f)}sd" for f in fields)), fields


class LookEncoder:
    """``pack(sim.look())``, byte for byte, without building the look's dicts (the server's fast
    path: the look is the largest message of a cycle and is built on the lockstep's critical path).

    The parts that do not change (map headers, keys, a player's id/side/unum/role/goalie) are packed
    once; a player's and the ball's floats go through one ``struct`` call.  Anything that is not a
    float where a float is expected (say an int a test placed) falls back to the Packer, so the bytes
    are always the Packer's.  tests/sim/test_golden.py compares both every cycle of a game."""

    def __init__(self, packer: msgpack.Packer) -> None:
        self._pack = pack = packer.pack
        self._array_header = packer.pack_array_header
        self._head = b"\x86" + pack("cycle")
        self._mode_key, self._score_key = pack("mode"), pack("score")
        self._ball_key, self._players_key, self._events_key = pack("ball") + b"\x84", pack("players"), pack("events")
        self._ball_struct, self._ball_fields = _float_struct(pack, _BALL_KEYS)
        self._pl_struct, self._pl_fields = _float_struct(pack, _PLAYER_FLOATS)
        self._prefixes: dict[tuple, bytes] = {}  # static part of a player entry

    def _prefix(self, pl) -> bytes:
        key = (pl.id, pl.side, pl.unum, pl.role, pl.goalie)
        pre = self._prefixes.get(key)
        if pre is None:
            pack = self._pack
            pre = b"\x8c" + b"".join(pack(k) + pack(v) for k, v in zip(_PLAYER_STATIC, key, strict=True))
            if len(self._prefixes) > 256:  # roles/goalie flags change only on a rejoin
                self._prefixes.clear()
            self._prefixes[key] = pre
        return pre

    def encode(self, sim) -> bytes:
        pack = self._pack
        ref, w = sim.referee, sim.world
        b = w.ball
        x, y, vx, vy = b.x, b.y, b.vx, b.vy
        if type(x) is type(y) is type(vx) is type(vy) is _F:
            fx, fy, fvx, fvy = self._ball_fields
            bx = self._ball_struct.pack(fx, x, fy, y, fvx, vx, fvy, vy)
        else:
            bx = pack({"x": x, "y": y, "vx": vx, "vy": vy})[1:]  # the map header is in _ball_key
        players = w.players
        parts = [self._head, pack(sim.cycle), self._mode_key, pack(ref.mode), self._score_key, pack(ref.score),
                 self._ball_key, bx, self._players_key,
                 self._array_header(len(players))]
        kx, ky, kvx, kvy, kb, kn, ks = self._pl_fields
        spack = self._pl_struct.pack
        for pl in players.values():
            x, y, vx, vy, body, neck, st = pl.x, pl.y, pl.vx, pl.vy, pl.body, pl.neck, pl.stamina
            if type(x) is type(y) is type(vx) is type(vy) is type(body) is type(neck) is type(st) is _F:
                parts.append(self._prefix(pl))
                parts.append(spack(kx, x, ky, y, kvx, vx, kvy, vy, kb, body, kn, neck, ks, st))
            else:
                parts.append(pack({"id": pl.id, "side": pl.side, "unum": pl.unum, "role": pl.role,
                                   "goalie": pl.goalie, "x": x, "y": y, "vx": vx, "vy": vy, "body": body,
                                   "neck": neck, "stamina": st}))
        parts.append(self._events_key)
        parts.append(pack(sim._events))
        return b"".join(parts)


_SELF_FLOATS = ("x", "y", "body", "neck", "stamina", "effort", "speed", "speed_dir")


class SenseEncoder:
    """``[pack(m) for m in sim.senses(pids)]``, byte for byte, building only the variable parts
    (the sense maps of a cycle are the server's most frequent messages; see :class:`LookEncoder`).

    The same calls in the same order as :meth:`Simulation.senses` (``self_state`` then, on a seeing
    cycle, ``see_wire``), so the random draws are the same; ``self``'s floats go through one
    ``struct`` call, the keys, the cycle and mode, an empty ``players`` or ``hear`` list and the
    ``full`` state are packed once.  Non-float values fall back to the Packer."""

    def __init__(self, packer: msgpack.Packer) -> None:
        self._pack = pack = packer.pack
        self._cycle_key, self._mode_key = pack("cycle"), pack("mode")
        self._self_key = pack("self") + b"\x89"
        self._players_key, self._ball_key = pack("players"), pack("ball")
        self._hear_key, self._full_key = pack("hear"), pack("full")
        self._self_struct, self._self_fields = _float_struct(pack, _SELF_FLOATS)
        self._views: dict[str, bytes] = {}  # view -> its "view" key and value

    def _view(self, view: str) -> bytes:
        b = self._views.get(view)
        if b is None:
            b = self._pack("view") + self._pack(view)
            if len(self._views) < 16:  # (only three valid widths)
                self._views[view] = b
        return b

    def encode(self, sim, pids: list[str]) -> list[bytes]:
        pack = self._pack
        w = sim.world
        players, cycle = w.players, sim.cycle
        perception = sim.perception
        self_state, see_wire, interval = perception.self_state, perception.see_wire, perception._interval
        hear = sim._hear
        head = self._cycle_key + pack(cycle) + self._mode_key + pack(sim.referee.mode) + self._self_key
        full = None
        if sim.params.fullstate:
            full = self._full_key + pack({"ball": perception.ball_state(w), "players": sim.players_wire()})
        packed_hear: dict[int, bytes] = {}  # id(list) -> bytes: usually one list heard by all
        spack = self._self_struct.pack
        kx, ky, kb, kn, ks, ke, ksp, ksd = self._self_fields
        players_key, ball_key, hear_key = self._players_key, self._ball_key, self._hear_key
        view_of, views = self._view, self._views
        out = []
        for pid in pids:
            pl = players[pid]
            x, y, body, speed, sdir = self_state(pl)   # speed and sdir are always floats (hypot, atan2)
            neck, st, eff = pl.neck, pl.stamina, pl.effort
            if type(x) is type(y) is type(body) is type(neck) is type(st) is type(eff) is _F:
                selfb = spack(kx, x, ky, y, kb, body, kn, neck, ks, st, ke, eff, ksp, speed, ksd, sdir) + (
                    views.get(pl.view) or view_of(pl.view))
            else:
                selfb = pack({"x": x, "y": y, "body": body, "neck": neck, "stamina": st, "effort": eff,
                              "speed": speed, "speed_dir": sdir, "view": pl.view})[1:]  # header in _self_key
            n = 5  # cycle, mode, self, players, hear
            ball = None
            if (cycle - pl.view_since) % interval[pl.view] == 0:  # Perception.sees
                ball, seen = see_wire(pl, w)
                seenb = pack(seen) if seen else b"\x90"
                if ball is not None:
                    n = 6
            else:
                seenb = b"\x90"
            heard = hear.get(pid, _NO_HEAR)
            hb = packed_hear.get(id(heard))
            if hb is None:
                hb = packed_hear[id(heard)] = pack(heard)
            parts = [_MAP_HEADERS[n + (full is not None)], head, selfb, players_key, seenb]
            if ball is not None:
                parts.append(ball_key)
                parts.append(pack(ball))
            parts.append(hear_key)
            parts.append(hb)
            if full is not None:
                parts.append(full)
            out.append(b"".join(parts))
        return out


_MAP_HEADERS = [bytes([0x80 | n]) for n in range(16)]
_NO_HEAR: list = []


# ---- reading a look's bytes without decoding it (the recent-records store, the viewer) -------------
_BALL_AT = b"\xa4ball\x84\xa1x\xcb"   # the ball map as LookEncoder packs it: "ball" {"x": float64 ...
_Y_AT = b"\xa1y\xcb"
_CYCLE_AT = b"\x86\xa5cycle"
_UINT = {0xcc: ">B", 0xcd: ">H", 0xce: ">I", 0xcf: ">Q"}


def look_ball_xy(data: bytes) -> tuple[float, float] | None:
    """The ball's x, y in a look's bytes (None: not LookEncoder's layout; decode it instead)."""
    i = data.find(_BALL_AT)
    if i < 0 or data[i + 17:i + 20] != _Y_AT or len(data) < i + 28:
        return None
    return struct.unpack_from(">d", data, i + 9)[0], struct.unpack_from(">d", data, i + 20)[0]


def look_cycle(data: bytes) -> int | None:
    """A look's cycle in its bytes (None: not LookEncoder's layout)."""
    if not data.startswith(_CYCLE_AT) or len(data) < 8:
        return None
    b = data[7]
    if b < 0x80:
        return b
    fmt = _UINT.get(b)
    if fmt is None or len(data) < 8 + struct.calcsize(fmt):
        return None
    return struct.unpack_from(fmt, data, 8)[0]
