"""N independent games in lockstep behind one server: the batch transport of ``--games N``.

Every game is the single-game core unchanged: its own :class:`sim_server.simulation.Simulation`
(world, referee, perception, noise generator seeded with its own seed).  :class:`BatchSim` steps
them together and has the part of the Simulation interface the server's loop uses, so
``sim_server.server.SimServer`` runs one game or N with the same code; only its
:class:`Transport` differs:

* one game (PROTOCOL.md): the keys ``player/{id}/sense``, ``player/{id}/cmd``, ``trainer/look``,
  ``trainer/cmd``, the payloads of common.protocol;
* N games (docs/protocol-extensions.md): the keys ``batch/player/{id}/sense``, ``batch/player/{id}/cmd``,
  ``batch/trainer/look``, ``batch/trainer/cmd`` carry a msgpack array of N binaries, binary k being
  exactly game k's single-game payload, so the single-game codecs and their validation apply to
  each game as they are; ``batch/player/{id}/error`` and ``batch/player/{id}/report`` (one game's
  message, when it happens) carry ``[k, payload]``.

A game whose trainer has said ``{"ev": "stop"}`` is **retired** two cycles later (its players heard
the stop in the next cycle's sense and are done): from then on it is not stepped, and its slot in
every batch payload is nil, in both directions.  A batch's games end at different cycles (a study's
trials differ by thousands of cycles), and a retired game costs nothing but its nil.

The per-message cost (zenoh's receive and send paths, the hand-off to Python) is paid once per
role and cycle for all N games; the per-game Python (physics, perception, encoding, the agents)
is paid N times (docs/benchmarks.md, "The cost model").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgpack

from common.batch import pack_one, unpack_batch
from common.keys import Keys, id_from_batch_key, id_from_key
from common.protocol import DecodeError
from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, SenseEncoder, decode_player_cmd, decode_trainer_cmd


@dataclass(frozen=True, slots=True)
class BatchCmd:
    """One role's cmds of one cycle, one per game (each a PlayerCmd or TrainerCmd)."""

    cycle: int
    games: tuple[Any, ...]

    @property
    def cmds(self) -> list[list]:
        """The trainer's commands of every game (what the server hands BatchSim.trainer_cmds; none
        for a nil slot)."""
        return [[] if g is None else g.cmds for g in self.games]


def decode_batch(data: bytes, games: int, decode_one: Callable[[bytes], Any]) -> BatchCmd | DecodeError:
    """Every game's cmd of a batch payload, each through the single-game decoder (None for a nil
    slot: nothing from that game); the batch is malformed when any game's cmd is, when the games'
    cycles differ, or when every slot is nil."""
    parts = unpack_batch(data, games)
    if isinstance(parts, DecodeError):
        return parts
    # equal bytes decode to equal cmds: many games send the same one in a cycle ({"cycle": t}, "done";
    # the trainer's empty cmd), decoded once and shared (nothing downstream changes a cmd)
    decoded: dict[bytes, Any] = {}
    cmds = []
    for k, part in enumerate(parts):
        if part is None:
            cmds.append(None)
            continue
        msg = decoded.get(part)
        if msg is None:
            msg = decoded[part] = decode_one(part)
            if isinstance(msg, DecodeError):
                return DecodeError(f"game {k}: {msg.reason}")
        cmds.append(msg)
    cycles = {c.cycle for c in cmds if c is not None}
    if len(cycles) > 1:
        return DecodeError(f"batch: the games' cmds are for different cycles {sorted(cycles)}")
    if not cycles:
        return DecodeError("batch: every game's slot is nil")
    return BatchCmd(cycles.pop(), tuple(cmds))


#: cycles from a game's stop say (the trainer's cmd of cycle t) to its retirement: its players hear
#: the stop in the sense of t + 1 and answer it, so nothing of the game is wanted from t + 2 on
RETIRE_AFTER = 2


class BatchSim:
    """N Simulations stepped together: game k is ``Simulation(params, seeds[k])``, the very game a
    single server with ``--seed seeds[k]`` would play.  Every participant plays in every game.
    A game is retired RETIRE_AFTER cycles after its trainer's stop say (see the module)."""

    def __init__(self, params: ServerParams, seeds: list[int | None]) -> None:
        self.params = params
        self.games = [Simulation(params, seed) for seed in seeds]
        self.cycle = self.games[0].cycle
        #: the games still played, and the cycle each retiring game retires at
        self.live: list[bool] = [True] * len(self.games)
        self._live_games = self.games
        self._retire_at: dict[int, int] = {}

    @property
    def referee(self):
        return self.games[0].referee

    @property
    def refused(self) -> int:
        return sum(g.refused for g in self.games)

    def join(self, side: str, unum: int, role: str = "", goalie: bool = False) -> None:
        for g in self.games:   # the rosters are the same: a refusal comes from the first game
            g.join(side, unum, role, goalie)

    def note(self, kind: str, pid: str) -> None:
        for g in self.games:
            g.note(kind, pid)

    def canonical_order(self) -> None:
        for g in self.games:
            g.canonical_order()

    @property
    def retired(self) -> int:
        """How many games are retired."""
        return self.live.count(False)

    def begin_step(self) -> None:
        for g in self._live_games:
            g.begin_step()

    def end_step(self) -> None:
        for g in self._live_games:
            g.end_step()
        self.cycle += 1
        if self._retire_at:
            due = [k for k, at in self._retire_at.items() if self.cycle >= at]
            for k in due:
                del self._retire_at[k]
                self.live[k] = False
            if due:
                self._live_games = [g for g, live in zip(self.games, self.live, strict=True) if live]

    def trainer_cmds(self, per_game: list[list[list]]) -> list[str]:
        problems = []
        live = self.live
        for k, (g, cmds) in enumerate(zip(self.games, per_game, strict=True)):
            if cmds and live[k]:
                problems += [f"game {k}: {p}" for p in g.trainer_cmds(cmds)]
                if k not in self._retire_at and _says_stop(cmds):
                    self._retire_at[k] = self.cycle + RETIRE_AFTER
        return problems

    def player_cmd(self, pid: str, cmd: BatchCmd) -> list[bytes]:
        """Apply each game's cmd of ``pid``; the errors as batch error payloads ``[k, error]``."""
        errors = []
        live = self.live
        for k, (g, c) in enumerate(zip(self.games, cmd.games, strict=True)):
            if c is None or not live[k]:
                continue
            for err in g.player_cmd(pid, c):
                errors.append(pack_one(k, msgpack.packb(err, use_bin_type=True)))
        return errors


def _says_stop(cmds: list[list]) -> bool:
    """Whether a game's trainer cmds hold the stop say (``["say", {"ev": "stop"}]``)."""
    for c in cmds:
        if c and c[0] == "say" and len(c) > 1 and isinstance(c[1], dict) and c[1].get("ev") == "stop":
            return True
    return False


@dataclass(frozen=True)
class Transport:
    """The keys and codecs of one server's lockstep (see the module docstring)."""

    games: int | None                       # None: PROTOCOL.md's one game
    sense_key: Callable[[str], str]
    error_key: Callable[[str], str]
    cmd_key: Callable[[str], str]
    look_key: str
    trainer_cmd_key: str
    id_of_cmd_key: Callable[[str], str | None]
    decode_player: Callable[[bytes], Any]
    decode_trainer: Callable[[bytes], Any]
    #: the senses of ``players`` (one payload each) and the look, of the server's simulation
    encode_senses: Callable[[Any, list[str]], list[bytes]]
    encode_look: Callable[[Any], bytes]
    #: the look the monitor and the game log get: the look itself, or game 0's of a batch
    monitor_look: Callable[[bytes], bytes]
    #: the payload of one error (the single game's map, packed by the server's packer) or the
    #: batch's ready bytes
    error_payload: Callable[[Any], bytes]


def single_transport(keys: Keys, packer: msgpack.Packer) -> Transport:
    return Transport(None, keys.sense, keys.error, keys.cmd, keys.look, keys.trainer_cmd, id_from_key,
                     decode_player_cmd, decode_trainer_cmd, SenseEncoder(packer).encode, LookEncoder(packer).encode,
                     lambda look: look, packer.pack)


class _BatchEncoders:
    """The batch payloads of a BatchSim's cycle: each game's bytes from the single-game encoders."""

    def __init__(self, packer: msgpack.Packer) -> None:
        self._senses = SenseEncoder(packer).encode
        self._look = LookEncoder(packer).encode
        self._pack = packer.pack
        self.first_look = b""

    def senses(self, bsim: BatchSim, players: list[str]) -> list[bytes]:
        encode, nil = self._senses, [None] * len(players)
        per_game = [encode(g, players) if live else nil for g, live in zip(bsim.games, bsim.live, strict=True)]
        pack = self._pack
        return [pack([senses[i] for senses in per_game]) for i in range(len(players))]

    def look(self, bsim: BatchSim) -> bytes:
        encode = self._look
        looks = [encode(g) if live else None for g, live in zip(bsim.games, bsim.live, strict=True)]
        if looks[0] is not None:   # a retired game 0 leaves its last look to the monitor
            self.first_look = looks[0]
        return self._pack(looks)


def batch_transport(keys: Keys, packer: msgpack.Packer, games: int) -> Transport:
    enc = _BatchEncoders(packer)
    return Transport(games, keys.batch_sense, keys.batch_error, keys.batch_cmd, keys.batch_look,
                     keys.batch_trainer_cmd, id_from_batch_key,
                     lambda data: decode_batch(data, games, decode_player_cmd),
                     lambda data: decode_batch(data, games, decode_trainer_cmd),
                     enc.senses, enc.look, lambda look: enc.first_look, lambda payload: payload)

