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
            v = _arg(a)
            if v is None:
                return None
            out.append(v)
        body = out
    neck = obj.get("neck")
    if neck is not None:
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
