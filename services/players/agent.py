"""The part of every player's logic that is not role specific: the world model and the episode
events the trainer says (docs/services.md, "The episode protocol over the trainer's say"):

* ``{"ev": "setup", "ep": n, ...}``  players have been placed; look around
* ``{"ev": "go", "ep": n}``            free_kick_l is set; choose your action now (t = 0)
* ``{"ev": "end", "ep": n, "outcome": ..., "pass": 0/1, "shot": 0/1, "reward": r}``
* ``{"ev": "stop"}``                   the run is over; exit 0

A role subclasses :class:`Agent` and implements :meth:`play` (one cycle of an episode in progress);
the base answers the other phases (setup: look around; idle: look at the ball).
"""

from __future__ import annotations

import math
from typing import Any

from common.protocol import InitReply, PlayerCmd
from services.players import skills
from services.players.world_model import WorldModel, merged_params
from services.run_config import check_strength, flag_type

IDLE, SETUP, PLAY = "idle", "setup", "play"
NARROW_WITHIN = 20.0   # metres: track a target this close with the narrow view (seen every cycle)


class Agent:
    role = ""
    goalie = False
    narrow_within = NARROW_WITHIN
    default_side = "l"
    default_unum = 1

    def __init__(self, side: str, unum: int):
        self.wm = WorldModel(side=side, unum=unum)
        self.phase = IDLE
        self.episode = -1
        self.t = 0            # cycles since "go"
        self.scan = 0
        self.done = False
        self.report_fn = None  # set by the process plumbing (player_base)

    # ---------------------------------------------------------------- process hooks
    @classmethod
    def add_arguments(cls, parser) -> None:  # pragma: no cover - overridden where needed
        pass

    @classmethod
    def from_args(cls, ns) -> Agent:
        return cls(ns.side, ns.unum)

    def on_joined(self, reply: InitReply) -> None:
        self.wm.params = merged_params(reply.server_params)

    # ---------------------------------------------------------------- one cycle
    def act(self, sense: Any) -> PlayerCmd:
        for h in getattr(sense, "hear", None) or ():
            if h.sender == "trainer" and isinstance(h.msg, dict) and h.msg.get("ev") == "setup":
                self.wm.forget()   # everything was just moved: old sightings are wrong
        self.wm.update(sense)
        cmd = PlayerCmd(self.wm.cycle)
        for h in self.wm.heard:
            if h.sender == "trainer" and isinstance(h.msg, dict):
                self.on_event(h.msg, cmd)
            elif h.sender not in ("trainer", "referee"):
                self.on_heard(h.sender, h.msg)
        if self.done:
            return cmd
        if self.phase == PLAY:
            self.t += 1
            self.play(cmd)
        elif self.phase == SETUP:
            self.setup_scan(cmd, self.scan)
            self.scan += 1
        else:
            self.idle(cmd)
        return cmd

    def on_event(self, ev: dict, cmd: PlayerCmd) -> None:
        kind = ev.get("ev")
        ep = ev.get("ep")
        if kind == "setup" and isinstance(ep, int):
            self.episode, self.phase, self.scan = ep, SETUP, 0
            self.on_setup(ev, cmd)
        elif kind == "go" and isinstance(ep, int):
            self.episode, self.phase, self.t = ep, PLAY, 0
            self.on_go(ev, cmd)
        elif kind == "end" and isinstance(ep, int):
            self.phase = IDLE
            self.on_end(ev, cmd)
        elif kind == "abort" and isinstance(ep, int):
            self.phase = IDLE
            self.on_abort(ev, cmd)
        elif kind == "stop":
            self.phase = IDLE
            self.done = True
            self.on_stop()

    # ---------------------------------------------------------------- role hooks
    def on_setup(self, ev: dict, cmd: PlayerCmd) -> None:
        pass

    def on_go(self, ev: dict, cmd: PlayerCmd) -> None:
        pass

    def on_end(self, ev: dict, cmd: PlayerCmd) -> None:
        pass

    def on_abort(self, ev: dict, cmd: PlayerCmd) -> None:
        """The trainer gave the episode up (a participant or cycles were lost): it will be replayed."""

    def on_stop(self) -> None:
        pass

    def on_heard(self, sender: str, msg: Any) -> None:
        pass

    def play(self, cmd: PlayerCmd) -> None:
        pass

    def idle(self, cmd: PlayerCmd) -> None:
        self.look(cmd)

    def setup_scan(self, cmd: PlayerCmd, k: int) -> None:
        """Between setup and go: head and view only, a different width every setup cycle.

        The server shows a view-width change at once in the next sense, so alternating the width
        gives a fresh sighting every setup cycle.  The body stays still: the trainer's second
        placement turns every player to the ball, and a body turn sent in the first setup cycle acts
        after it but was computed from the body before it, which left opponents facing away from
        the play (117 of 150 episodes for the defender, found in recorded games).  A role that must
        turn (the receiver looks back at the box) does so from the second setup cycle on."""
        cmd.view = self.setup_view(k)
        cmd.neck = skills.setup_neck(self.wm)

    def setup_view(self, k: int) -> str:
        """A different width every setup cycle (a change shows at once in the next sense)."""
        if k == 0:
            return "wide" if self.wm.view != "wide" else "normal"
        return "normal" if self.wm.view != "normal" else "wide"

    # ---------------------------------------------------------------- helpers
    def look(self, cmd: PlayerCmd, target: tuple[float, float] | None = None, max_age: int = 2) -> None:
        """Keep the head on the ball (or on ``target``) while it is fresh; scan when it is not."""
        wm = self.wm
        if target is None:
            ball = wm.ball
            if ball.seen >= 0 and wm.cycle - ball.seen <= max_age:   # known and fresh (WorldModel.ball_age)
                target = (ball.x, ball.y)
        if target is not None:
            tx, ty = target
            rel = wm.rel_dir_to(tx, ty)
            if abs(rel) <= 90.0 + 25.0:
                # head on the target (skills.look_at, with the direction at hand); narrow view (a
                # sighting every cycle) when it is near, else normal
                cmd.neck = skills.neck_to(wm, rel)
                view = "narrow" if math.hypot(tx - wm.x, ty - wm.y) < self.narrow_within else "normal"
                if wm.view != view:
                    cmd.view = view
                return
        cmd.neck, cmd.view = skills.look_around(wm, self.scan)
        self.scan += 1


class StrengthParams:
    """What the one ``--strength`` knob in [0, 1] of a non-learning opponent sets.

    reaction delay ``round(3 * (1 - strength))`` cycles after the ball starts moving; dash power
    ``40 + 60 * strength``; interception look-ahead ``4 + (max_lookahead - 4) * strength`` cycles.
    ConfigError (services.run_config.check_strength) for a strength outside [0, 1].
    """

    def __init__(self, strength: float = 1.0, max_lookahead: int = 30):
        self.strength = strength = check_strength(strength)
        self.delay = int(round(3 * (1.0 - strength)))
        self.power = 40.0 + 60.0 * strength
        self.lookahead = int(round(4 + (max_lookahead - 4) * strength))


class OpponentAgent(Agent):
    """A non-learning opponent with one ``--strength`` knob in [0, 1] (the defender, the goalie)."""

    @classmethod
    def add_arguments(cls, parser) -> None:
        parser.add_argument("--strength", type=flag_type("--strength", float, check_strength), default=1.0,
                            help="playing strength in [0, 1] (default 1)")

    @classmethod
    def from_args(cls, ns):
        return cls(ns.side, ns.unum, ns.strength)
