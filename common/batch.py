"""The batch payloads of ``--games N`` (docs/protocol-extensions.md), for the server and the clients.

* per cycle (sense, cmd, look, trainer cmd): a msgpack array of N binaries, binary k being exactly
  game k's single-game payload (:func:`pack_batch`, :func:`unpack_batch`), so each game's payload
  goes through the single-game codec of common.protocol and its validation unchanged; an element
  is nil instead for a game the server has retired (its trainer said stop: nothing more is
  simulated, sent or answered for it);
* one game's occasional message (an error): ``[k, payload]`` (:func:`pack_one`, :func:`unpack_one`);
* the learners' reports of one cycle, of any games: ``[k1, payload1, k2, payload2, ...]``
  (:func:`pack_many`, :func:`unpack_many`), one message a cycle instead of one per game and episode
  (a single report is byte for byte :func:`pack_one`'s ``[k, payload]``).
"""

from __future__ import annotations

from typing import Any

import msgpack

from common.protocol import DecodeError, decode

#: the most games one server runs (a batch payload of 40 games' senses is about 20 kB)
MAX_GAMES = 256


def check_games(n: Any, flag: str = "--games") -> int:
    """A game count 1..MAX_GAMES; ValueError naming ``flag`` otherwise."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_GAMES:
        raise ValueError(f"{flag} must be an integer in 1..{MAX_GAMES}, got {n!r}")
    return n


def pack_batch(parts: list[bytes | None]) -> bytes:
    """The batch payload of N single-game payloads: a msgpack array of N binaries (None: nil, a
    retired game's slot)."""
    return msgpack.packb(parts, use_bin_type=True)


def encode_batch(msgs: list) -> bytes:
    """``pack_batch([encode(m) for m in msgs])``, byte for byte (common.protocol.encode: a message
    dataclass or a plain dict; None: a retired game's nil slot), through one Packer for the batch:
    ``msgpack.packb`` sets up a Packer per call, which is most of the cost of packing a small cmd."""
    pack = msgpack.Packer(use_bin_type=True).pack
    return pack([None if m is None else pack(m if isinstance(m, dict) else m.to_wire()) for m in msgs])


def unpack_batch(data: bytes, games: int) -> list[bytes | None] | DecodeError:
    """The N single-game payloads of a batch payload (None for a retired game's nil slot), or why
    it is none (never raises)."""
    try:
        obj = msgpack.unpackb(data, raw=False)
    except Exception as exc:
        return DecodeError(f"batch: not msgpack: {type(exc).__name__}")
    if type(obj) is not list or len(obj) != games:
        n = len(obj) if type(obj) is list else type(obj).__name__
        return DecodeError(f"batch: expected an array of {games} game payloads, got {n}")
    for k, part in enumerate(obj):
        if type(part) is not bytes and part is not None:
            return DecodeError(f"batch: game {k}'s payload must be binary or nil, got {type(part).__name__}")
    return obj


def decode_batch_of(data: bytes, games: int, cls: type) -> list | DecodeError:
    """The N decoded messages of type ``cls`` (a common.protocol message; None for a retired game)
    of a batch payload, or why they are none: the batch's own shape, or the first game whose payload
    is not a valid ``cls``."""
    parts = unpack_batch(data, games)
    if not isinstance(parts, list):
        return parts
    msgs = [None if part is None else decode(part, cls) for part in parts]
    for k, msg in enumerate(msgs):
        if isinstance(msg, DecodeError):
            return DecodeError(f"game {k}: {msg.reason}")
    return msgs


def pack_one(game: int, payload: bytes) -> bytes:
    """One game's message on a batch key (an error, a lone report): ``[game, payload]``."""
    return pack_many([(game, payload)])


def pack_many(items: list[tuple[int, bytes]]) -> bytes:
    """Several games' messages on one batch key in one payload: ``[k1, payload1, k2, payload2, ...]``
    (one item: :func:`pack_one`'s bytes)."""
    flat: list = []
    for game, payload in items:
        flat.append(game)
        flat.append(payload)
    return msgpack.packb(flat, use_bin_type=True)


def unpack_many(data: bytes, games: int = MAX_GAMES) -> list[tuple[int, bytes]] | DecodeError:
    """The ``(game, payload)`` items of :func:`pack_many`'s (or :func:`pack_one`'s) bytes, games
    ``0..games - 1``, or why not (never raises; one bad item refuses the whole message)."""
    try:
        obj = msgpack.unpackb(data, raw=False)
    except Exception as exc:
        return DecodeError(f"batch: not msgpack: {type(exc).__name__}")
    if type(obj) is not list or not obj or len(obj) % 2 or len(obj) > 2 * MAX_GAMES:
        return DecodeError(f"batch: expected [game, payload, ...] (1..{MAX_GAMES} pairs)")
    items = []
    for i in range(0, len(obj), 2):
        game, payload = obj[i], obj[i + 1]
        if type(game) is not int or not 0 <= game < games or type(payload) is not bytes:
            return DecodeError(f"batch: item {i // 2}: expected game 0..{games - 1} and a binary payload")
        items.append((game, payload))
    return items


def unpack_one(data: bytes, games: int) -> tuple[int, bytes] | DecodeError:
    """``(game, payload)`` of :func:`pack_one`'s bytes, or why not (never raises): :func:`unpack_many`
    holding exactly one item."""
    items = unpack_many(data, games)
    if isinstance(items, DecodeError):
        return items
    if len(items) != 1:
        return DecodeError(f"batch: expected one [game, payload], got {len(items)}")
    return items[0]
