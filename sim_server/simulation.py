"""One game, cycle by cycle, without any I/O: the order of a step and the command semantics.

:class:`Simulation` is what server.py drives and what the unit tests drive directly.  A step from
cycle t to t+1 is::

    sim.begin_step()
    sim.trainer_cmds([...])             # trainer commands for t, first
    sim.player_cmd(pid, PlayerCmd(...))  # each player's cmd for t: kick/turn/neck act now, dash is stored
    sim.end_step()                      # physics.step, referee.analyse, update_stamina; cycle = t+1
    sim.sense(pid), sim.look()          # the messages of cycle t+1

Refused commands come back from :meth:`player_cmd` as ErrorMsg wire maps.  Everything produced in the
step (events, heard messages) is stamped with cycle t, the cycle of the commands that caused it, and
reaches the clients in the messages of cycle t+1.
"""

from __future__ import annotations

import math
import random
from typing import Any

from common.keys import player_id
from common.protocol import PlayerCmd, say_problem
from sim_server import physics
from sim_server.params import ServerParams
from sim_server.perception import Perception
from sim_server.physics import Player, World
from sim_server.referee import Referee, catch_allowed, kick_allowed


class JoinRefused(Exception):
    """Why an init request cannot be accepted (the reply's ``error``)."""


def _capped(vx: float, vy: float, vmax: float) -> tuple[float, float]:
    """(vx, vy) scaled down to length ``vmax`` when longer (the direction kept)."""
    if abs(vx) <= vmax and abs(vy) <= vmax:
        speed = math.hypot(vx, vy)
        if speed <= vmax:
            return vx, vy
    big = max(abs(vx), abs(vy))   # scale first: hypot of 1e308s overflows to inf
    ux, uy = vx / big, vy / big
    k = vmax / math.hypot(ux, uy)
    return ux * k, uy * k


class Simulation:
    """World + referee + perception, and the rules of what a command does."""

    def __init__(self, params: ServerParams, seed: int | None = None) -> None:
        self.params = params
        if seed is None and params.seed >= 0:
            seed = params.seed
        self.rng = random.Random(seed)
        self.world = World(params, self.rng)
        self.referee = Referee(self.world)
        self.perception = Perception(params, self.rng)
        self.cycle = 0
        self._says: list[tuple[str, int, str]] = []  # player says of this step
        self._common: list[dict[str, Any]] = []  # trainer says of this step
        self._hear: dict[str, list[dict]] = {}  # what each player hears in the next sense
        self._events: list[dict[str, Any]] = []  # events of the step into the current cycle
        self._notes: list[tuple[str, str]] = []  # roster events (left/joined) for the next step's events
        self._players_wire: list[dict] | None = None
        self._prev_ball = (0.0, 0.0)
        self.refused = 0

    # ---- joining ---------------------------------------------------------------------------
    def join(self, side: str, unum: int, role: str = "", goalie: bool = False) -> Player:
        """Add a player (or return the existing one: a rejoin continues where it was).

        New players stand outside the touch line at y = -(pitch_width/2 + 2), x = -3*unum on side l
        and +3*unum on side r, until the trainer or a move places them.
        """
        try:
            pid = player_id(side, unum)
        except ValueError as exc:
            raise JoinRefused(str(exc)) from None
        existing = self.world.players.get(pid)
        if goalie and any(p.goalie and p.side == side and p.id != pid for p in self.world.players.values()):
            raise JoinRefused(f"side {side} already has a goalie")
        if existing is not None:
            existing.role = role or existing.role
            existing.goalie = goalie
            return existing
        x = -3.0 * unum if side == "l" else 3.0 * unum
        y = -(self.params.pitch_width / 2.0 + 2.0)
        pl = self.world.add_player(pid, side, unum, role, goalie, x=x, y=y, cycle=self.cycle)
        self._players_wire = None
        return pl

    def note(self, kind: str, pid: str) -> None:
        """A roster event ("left": a participant's liveliness token vanished; "joined": it joined or
        rejoined) for the events of the next step, so that the trainer sees it in its look."""
        self._notes.append((kind, pid))

    def canonical_order(self) -> None:
        """Order the players by id (l1, l2, ..., r1, ...), whatever order they joined in: every
        per-player loop (physics, perception, hearing) then draws its noise in the same order."""
        players = self.world.players
        ordered = {pid: players[pid] for pid in sorted(players)}
        players.clear()
        players.update(ordered)
        self._players_wire = None

    # ---- a step ----------------------------------------------------------------------------
    def begin_step(self) -> None:
        self.world.begin_step()
        self.referee.begin_step()
        self._says.clear()
        self._common.clear()
        self._prev_ball = (self.world.ball.x, self.world.ball.y)

    def trainer_cmds(self, cmds: list[list]) -> list[str]:
        """Apply the trainer's commands (already validated by the codec); returns refusal reasons."""
        w, t = self.world, self.cycle
        problems = []
        for c in cmds:
            name = c[0]
            if name == "move":
                problem = self._trainer_move(*c[1:])
                if problem:
                    problems.append(problem)
            elif name == "change_mode":
                self.referee.change_mode(c[1], t)
            elif name == "recover":
                for pl in w.players.values():
                    w.recover(pl)
            elif name == "say":
                self._common.append({"from": "trainer", "cycle": t, "msg": c[1]})
        return problems

    def _trainer_move(self, target: str, x: float | None, y: float | None, body: float | None = None,
                      vx: float | None = None, vy: float | None = None) -> str | None:
        """``["move", id|"ball", x, y, body?, vx?, vy?]``: anything, anywhere, at any time."""
        w, p = self.world, self.params
        if x is None or y is None:
            return "move needs x and y"
        # any finite number is legal on the wire: keep what a move places inside the pitch and its
        # margin, and its speed within the server's limit (a move of 1e308 once made NaN positions)
        mx, my = p.pitch_length / 2.0 + p.pitch_margin, p.pitch_width / 2.0 + p.pitch_margin
        x, y = physics.clamp(x, -mx, mx), physics.clamp(y, -my, my)
        vx, vy = _capped(vx or 0.0, vy or 0.0, p.ball_speed_max if target == "ball" else p.player_speed_max)
        if body is not None and not -360.0 <= body <= 360.0:
            body = math.remainder(body, 360.0)
        if target == "ball":  # also takes the ball from a goalie holding it
            physics.place_ball(w, x, y, vx, vy)
            self._prev_ball = (x, y)  # a teleport is no goal and no out
            return None
        pl = w.players.get(target)
        if pl is None:
            return f"move: no player {target} has joined"
        if w.ball.holder == target:  # a goalie moved by the trainer lets the ball go where it was
            w.ball.holder = None
        physics.place_player(w, pl, x, y, body, vx, vy)
        return None

    def player_cmd(self, pid: str, cmd: PlayerCmd) -> list[dict[str, Any]]:
        """Apply one player's cmd for this cycle; returns ErrorMsg wire maps for refused parts."""
        w, p, t = self.world, self.params, self.cycle
        pl = w.players[pid]
        errors: list[dict[str, Any]] = []
        if cmd.say is not None:
            problem = say_problem(cmd.say, p.say_msg_size)
            if problem:
                errors.append({"cycle": t, "command": "say", "reason": problem})
            else:
                self._says.append((pid, t, cmd.say))
        if cmd.neck is not None:
            physics.turn_neck(w, pl, cmd.neck)
        if cmd.view is not None and cmd.view != pl.view:
            pl.view = cmd.view
            pl.view_since = t + 1
        if cmd.body:
            reason = self._body(pl, cmd.body)
            if reason:
                errors.append({"cycle": t, "command": cmd.body[0], "reason": reason})
        self.refused += len(errors)
        return errors

    def _body(self, pl: Player, body: list) -> str | None:
        w, ref = self.world, self.referee
        name = body[0]
        if name == "dash":
            physics.dash(w, pl, body[1], body[2] if len(body) > 2 else 0.0)
        elif name == "turn":
            physics.turn(w, pl, body[1])
        elif name == "kick":
            if not kick_allowed(ref.mode):
                return f"kick is not allowed in {ref.mode}"
            reason = physics.kick(w, pl, body[1], body[2])
            if reason is not None:
                ref.on_failed_kick(pl.id, math.hypot(w.ball.x - pl.x, w.ball.y - pl.y), self.cycle)
            return reason
        elif name == "catch":
            if not pl.goalie:
                return "only a goalie can catch"
            if not catch_allowed(ref.mode):
                return f"catch is not allowed in {ref.mode}"
            result = physics.catch(w, pl, body[1])
            if result.startswith("refused: "):
                return result.removeprefix("refused: ")
            if result == "caught":
                ref.on_catch(pl.id, self.cycle)
        elif name == "move":
            problem = ref.move_problem(pl.id)
            if problem:
                return problem
            x, y = self._clamp_move(pl, body[1], body[2])
            if w.ball.holder == pl.id:
                pl.goalie_moves += 1
            physics.place_player(w, pl, x, y)
        return None

    def _clamp_move(self, pl: Player, x: float, y: float) -> tuple[float, float]:
        p = self.params
        if self.world.ball.holder == pl.id:  # the goalie stays inside its penalty area
            half = p.pitch_length / 2.0
            lo, hi = (-half, -half + p.penalty_area_length) if pl.side == "l" else (half - p.penalty_area_length, half)
            return physics.clamp(x, lo, hi), physics.clamp(y, -p.penalty_area_width / 2, p.penalty_area_width / 2)
        mx, my = p.pitch_length / 2.0 + p.pitch_margin, p.pitch_width / 2.0 + p.pitch_margin
        return physics.clamp(x, -mx, mx), physics.clamp(y, -my, my)

    def end_step(self) -> None:
        """Physics, referee, stamina; advance to the next cycle and prepare what is heard."""
        w, ref, t = self.world, self.referee, self.cycle
        physics.step(w)
        ref.analyse(t, self._prev_ball)
        physics.update_stamina(w)
        self.cycle = t + 1
        if w.events or ref.events or self._notes:
            self._events = [{"type": kind, "cycle": t, "by": by} if by else {"type": kind, "cycle": t}
                            for kind, by in (*w.events, *ref.events, *self._notes)]
            self._notes.clear()
        else:  # the usual cycle (no comprehension to set up)
            self._events = []
        common = self._common + [{"from": "referee", "cycle": t, "msg": m} for m in ref.calls] if ref.calls \
            else self._common.copy()
        perception = self.perception
        if self._says:
            self._hear = {pid: perception.hear_wire(pl, w, self._says, common) for pid, pl in w.players.items()}
        else:  # the usual cycle: everybody hears the same (read-only) list
            self._hear = dict.fromkeys(w.players, common)
        self._players_wire = None

    def step(self) -> None:
        """A step with no commands at all."""
        self.begin_step()
        self.end_step()

    # ---- messages of the current cycle ------------------------------------------------------
    def sense(self, pid: str) -> dict[str, Any]:
        """The sense wire map of the current cycle for ``pid``."""
        w = self.world
        pl = w.players[pid]
        perception = self.perception
        msg: dict[str, Any] = {"cycle": self.cycle, "mode": self.referee.mode, "self": perception.self_wire(pl)}
        if perception.sees(pl, self.cycle):
            ball, players = perception.see_wire(pl, w)
            msg["players"] = players
            if ball is not None:
                msg["ball"] = ball
        else:
            msg["players"] = []
        msg["hear"] = self._hear.get(pid, [])
        if self.params.fullstate:
            msg["full"] = {"ball": perception.ball_state(w), "players": self.players_wire()}
        return msg

    def senses(self, pids: list[str]) -> list[dict[str, Any]]:
        """``[self.sense(pid) for pid in pids]``, built in one go (the server's per-cycle call)."""
        w = self.world
        players, cycle, mode = w.players, self.cycle, self.referee.mode
        perception = self.perception
        self_wire, see_wire, interval = perception.self_wire, perception.see_wire, perception._interval
        hear = self._hear
        full = None
        if self.params.fullstate:
            full = {"ball": perception.ball_state(w), "players": self.players_wire()}
        out = []
        for pid in pids:
            pl = players[pid]
            msg: dict[str, Any] = {"cycle": cycle, "mode": mode, "self": self_wire(pl)}
            if (cycle - pl.view_since) % interval[pl.view] == 0:  # Perception.sees
                ball, seen = see_wire(pl, w)
                msg["players"] = seen
                if ball is not None:
                    msg["ball"] = ball
            else:
                msg["players"] = []
            msg["hear"] = hear.get(pid, [])
            if full is not None:
                msg["full"] = full
            out.append(msg)
        return out

    def players_wire(self) -> list[dict]:
        if self._players_wire is None:
            self._players_wire = self.perception.player_states(self.world)
        return self._players_wire

    def look(self) -> dict[str, Any]:
        """The look wire map of the current cycle (also the monitor record)."""
        ref = self.referee
        return {"cycle": self.cycle, "mode": ref.mode, "score": dict(ref.score),
                "ball": self.perception.ball_state(self.world), "players": self.players_wire(),
                "events": self._events}
