"""What one player believes about the field, built from its own sense messages.

The world model is pure (no bus): feed it one ``Sense`` a cycle with :meth:`WorldModel.update` and
read positions in global coordinates (metres, degrees from +x towards +y, as PROTOCOL.md).

* Self pose comes from ``sense.self`` (the server's noisy self-localisation).
* The ball and the other players come from their relative ``dist``/``dir`` (relative to the head),
  turned into global positions with the believed pose.  Each object keeps the cycle it was last
  seen; between sightings the ball is extrapolated with the rcssserver motion model
  (``pos += v``, ``v *= ball_decay``), players stay where they were last seen.
* With ``sense.full`` (the server's fullstate option) exact positions and velocities replace the
  estimates, including the player's own pose.

:meth:`WorldModel.update` reads the attributes of a decoded ``common.protocol.Sense`` (the codec has
validated types and finiteness), nothing else.  Finite is not plausible: a hostile or broken sender
can put 1e308 in a position, whose distances then overflow to inf in the players' planning.  So every
position the model believes is clipped to :data:`WORLD_LIMIT` metres and every velocity to
:data:`SPEED_LIMIT` metres a cycle (far beyond what a real server reports), and a NaN reached by
such arithmetic is read as 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from common.geometry import Pitch, norm_deg
from sim_server.params import ServerParams

#: no believed coordinate is farther than this from the centre (the pitch is 105 x 68 m)
WORLD_LIMIT = 1000.0
#: the most cycles a ball unseen is moved along its decaying path in one update (0.94 ** 300 < 1e-8)
EXTRAPOLATE_MAX = 300
#: no believed speed component is larger than this, in metres a cycle (a kicked ball: at most 3)
SPEED_LIMIT = 100.0


def _clip(v: float, limit: float) -> float:
    """``v`` within +-limit (NaN -> 0.0)."""
    if -limit <= v <= limit:
        return v
    return limit if v > limit else -limit if v < -limit else 0.0


#: the parameter table's defaults: a world model's parameters until its init reply has come
TABLE_DEFAULTS = ServerParams()


def merged_params(server_params: Mapping[str, Any] | None) -> ServerParams:
    """The server parameters a player plays with: the init reply's ``server_params`` where it has a
    value, the table's default (sim_server/params.py) where it has none (:meth:`ServerParams.from_reply`)."""
    return ServerParams.from_reply(server_params)


@dataclass
class Tracked:
    """One object's believed global state and the cycle it was last seen (-1: never)."""

    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    seen: int = -1
    side: str | None = None
    unum: int | None = None
    goalie: bool = False
    body: float | None = None

    def known(self) -> bool:
        return self.seen >= 0


@dataclass
class WorldModel:
    """A player's belief, updated once per sense.

    Parameters
    ----------
    side, unum : the player's own side (``"l"``/``"r"``) and uniform number.
    params : the server's parameters (:func:`merged_params` of the init reply; the table's defaults
        until then), read by name as in rcssserver's table: ``wm.params.ball_decay``.

    Attributes
    ----------
    cycle, mode : of the last sense.
    x, y, body, neck, vx, vy, stamina : own state (global; ``neck`` relative to the body).
    ball : :class:`Tracked` ball (``seen`` = last cycle it was seen or given exactly).
    players : dict id -> :class:`Tracked` for the other players (ids such as ``"r2"``; an unidentified
        player is matched to the nearest known one of a compatible side, else kept as ``"?n"``).
    heard : messages heard in the last sense, the player's own echo excluded.
    """

    side: str = "l"
    unum: int = 1
    params: ServerParams = TABLE_DEFAULTS
    cycle: int = -1
    mode: str = ""
    x: float = 0.0
    y: float = 0.0
    body: float = 0.0
    neck: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    stamina: float = 8000.0
    view: str = "normal"
    ball: Tracked = field(default_factory=Tracked)
    players: dict[str, Tracked] = field(default_factory=dict)
    heard: list = field(default_factory=list)   # common.protocol.Heard of the last sense, own echo excluded
    _anon: int = 0
    _pitch: tuple[ServerParams, Pitch] | None = field(default=None, repr=False)
    _path_memo: tuple[tuple, tuple] | None = field(default=None, repr=False)   # the newest ball_path: (key, path)

    @property
    def my_id(self) -> str:
        return f"{self.side}{self.unum}"

    @property
    def head(self) -> float:
        return norm_deg(self.body + self.neck)

    @property
    def pitch(self) -> Pitch:
        """The pitch of :attr:`params` (worked out again only when ``params`` is replaced)."""
        cached = self._pitch
        if cached is None or cached[0] is not self.params:
            cached = self._pitch = (self.params, Pitch.from_params(self.params))
        return cached[1]

    # ------------------------------------------------------------------ update
    def update(self, sense: Any) -> None:
        """Fold one sense message (a decoded ``common.protocol.Sense``) into the belief."""
        prev_cycle = self.cycle
        self.cycle = sense.cycle
        self.mode = sense.mode or self.mode
        me = sense.me
        self.x, self.y = _clip(me.x, WORLD_LIMIT), _clip(me.y, WORLD_LIMIT)
        self.body, self.neck = me.body, me.neck
        self.stamina, self.view = me.stamina, me.view or self.view
        speed = _clip(me.speed or 0.0, SPEED_LIMIT)
        if speed:
            a = math.radians(me.speed_dir or 0.0)   # freekick's sim: global direction (rcssserver: head-relative)
            self.vx, self.vy = speed * math.cos(a), speed * math.sin(a)
        else:
            self.vx = self.vy = 0.0
        my_id = self.my_id
        self.heard = [h for h in sense.hear if h.sender != my_id] if sense.hear else []
        if sense.full is not None:
            self._update_full(sense.full)
            return
        head = norm_deg(self.body + self.neck)   # the head direction the sightings are relative to
        self._update_ball(sense.ball, prev_cycle, head)
        update_player = self._update_player
        for p in sense.players:
            update_player(p, head)

    def _update_full(self, full: Any) -> None:
        b = full.ball
        W, V = WORLD_LIMIT, SPEED_LIMIT
        self.ball = Tracked(_clip(b.x, W), _clip(b.y, W), _clip(b.vx, V), _clip(b.vy, V), self.cycle)
        my_id = self.my_id
        for p in full.players:
            pid = p.id or f"{p.side}{p.unum}"
            x, y, vx, vy = _clip(p.x, W), _clip(p.y, W), _clip(p.vx, V), _clip(p.vy, V)
            if pid == my_id:
                self.x, self.y, self.vx, self.vy, self.body = x, y, vx, vy, p.body
                continue
            self.players[pid] = Tracked(x, y, vx, vy, self.cycle, p.side, p.unum, p.goalie, p.body)

    def _update_ball(self, b: Any, prev_cycle: int, head: float) -> None:
        decay = self.params.ball_decay
        ball = self.ball
        if b is None:
            if ball.known():   # extrapolate along the decaying path
                # bounded: after EXTRAPOLATE_MAX cycles the decayed ball has stopped (a sense whose
                # cycle jumps by 2**53 must not loop that long)
                for _ in range(min(EXTRAPOLATE_MAX, max(0, self.cycle - max(prev_cycle, ball.seen)))):
                    ball.x += ball.vx
                    ball.y += ball.vy
                    ball.vx *= decay
                    ball.vy *= decay
            return
        dist = b.dist
        a = math.radians(head + b.dir)   # relative to the head -> global
        bx, by = self.x + dist * math.cos(a), self.y + dist * math.sin(a)
        dist_chg, dir_chg = b.dist_chg, b.dir_chg
        if dist_chg is not None and dir_chg is not None:
            # relative radial + tangential velocity, then add our own velocity
            vr, vt = float(dist_chg), math.radians(float(dir_chg)) * dist
            vx = vr * math.cos(a) - vt * math.sin(a) + self.vx
            vy = vr * math.sin(a) + vt * math.cos(a) + self.vy
            if ball.known() and 0 < self.cycle - ball.seen <= 3:
                # dist_chg is coarse (quantised to 2 % of the distance): blend with the prediction
                # unless the ball obviously changed course (a kick)
                steps = self.cycle - ball.seen
                px, py = ball.vx * decay ** steps, ball.vy * decay ** steps
                if math.hypot(vx - px, vy - py) < 0.5:
                    vx, vy = 0.5 * (vx + px), 0.5 * (vy + py)
        elif ball.known() and ball.seen == self.cycle - 1:
            vx, vy = (bx - ball.x) * decay, (by - ball.y) * decay
        elif ball.known():
            vx, vy = ball.vx, ball.vy
        else:
            vx = vy = 0.0
        W, V = WORLD_LIMIT, SPEED_LIMIT
        self.ball = Tracked(_clip(bx, W), _clip(by, W), _clip(vx, V), _clip(vy, V), self.cycle)

    def _update_player(self, p: Any, head: float) -> None:
        dist = p.dist
        a = math.radians(head + p.dir)   # relative to the head -> global
        px = _clip(self.x + dist * math.cos(a), WORLD_LIMIT)
        py = _clip(self.y + dist * math.sin(a), WORLD_LIMIT)
        side, unum, goalie, body = p.side, p.unum, p.goalie, p.body
        if side is not None and unum is not None:
            pid = f"{side}{unum}"
            self._absorb_anonymous(pid, px, py, side)
        else:
            pid = self._match(px, py, side, goalie)
        old = self.players.get(pid)
        vx = vy = 0.0
        if old is not None and old.seen == self.cycle - 1:
            decay = self.params.player_decay
            vx, vy = (px - old.x) * decay, (py - old.y) * decay
        self.players[pid] = Tracked(px, py, vx, vy, self.cycle,
                                    side if side is not None else (old.side if old else None),
                                    unum if unum is not None else (old.unum if old else None),
                                    goalie or (old.goalie if old else False),
                                    float(body) if body is not None else None)

    def _absorb_anonymous(self, pid: str, px: float, py: float, side: str) -> None:
        """An identified sighting replaces anonymous tracks that were most likely the same player."""
        for k in [k for k, t in self.players.items() if k.startswith("?") and t.seen != self.cycle
                  and (t.side is None or t.side == side)
                  and math.hypot(t.x - px, t.y - py) <= 3.0 + 1.2 * (self.cycle - t.seen)]:
            del self.players[k]

    def _match(self, px: float, py: float, side: str | None, goalie: bool) -> str:
        best, best_d = None, float("inf")
        for pid, t in self.players.items():
            if t.seen == self.cycle:
                continue
            if side is not None and t.side is not None and t.side != side:
                continue
            if goalie and not t.goalie:
                continue
            d = math.hypot(t.x - px, t.y - py)
            if d < best_d and d <= 3.0 + 1.2 * (self.cycle - t.seen):   # a player runs ~1 m a cycle
                best, best_d = pid, d
        if best is not None:
            return best
        self._anon += 1
        return f"?{self._anon}"

    def forget(self) -> None:
        """Drop every sighting (the trainer has just moved everything)."""
        self.ball = Tracked()
        self.players.clear()

    # ------------------------------------------------------------------ queries
    def ball_age(self) -> int:
        """Cycles since the ball was last seen (0 when a sense's cycle went back before that sighting)."""
        return max(0, self.cycle - self.ball.seen) if self.ball.known() else 10**6

    def ball_dist(self) -> float:
        return math.hypot(self.ball.x - self.x, self.ball.y - self.y)

    def kickable(self) -> bool:
        """The believed ball is in my kickable area (an unseen, extrapolated ball needs a margin)."""
        if not self.ball.known():
            return False
        age = self.ball_age()
        margin = 0.0 if age == 0 else 0.25 * age
        return self.ball_dist() <= self.pitch.kickable - margin

    def dir_to(self, tx: float, ty: float) -> float:
        """Global direction from me to a point, degrees."""
        return math.degrees(math.atan2(ty - self.y, tx - self.x))

    def rel_dir_to(self, tx: float, ty: float) -> float:
        """Direction to a point relative to my body, degrees in (-180, 180]."""
        return norm_deg(self.dir_to(tx, ty) - self.body)

    def teammates(self) -> dict[str, Tracked]:
        return {k: t for k, t in self.players.items() if t.side == self.side}

    def opponents(self) -> dict[str, Tracked]:
        return {k: t for k, t in self.players.items() if t.side is not None and t.side != self.side}

    def player(self, pid: str) -> Tracked | None:
        return self.players.get(pid)

    def find(self, pid: str) -> Tracked | None:
        """The track of ``pid``, or else the freshest unidentified track of its side (far players
        are seen without their uniform number), or None."""
        t = self.players.get(pid)
        if t is not None:
            return t
        side = pid[:1]
        anon = [t for k, t in self.players.items() if k.startswith("?") and t.side == side]
        return max(anon, key=lambda t: t.seen) if anon else None

    def age(self, pid: str) -> int:
        t = self.players.get(pid)
        return self.cycle - t.seen if t is not None and t.known() else 10**6

    def ball_path(self, n: int) -> tuple[tuple[float, float], ...]:
        """Predicted ball positions after 1..n cycles (no noise).  The newest path is kept: an agent
        asks for the same one several times a cycle (who is fastest, where the goal line is crossed)."""
        d = self.params.ball_decay
        b = self.ball
        key = (b.x, b.y, b.vx, b.vy, n, d)
        memo = self._path_memo
        if memo is not None and memo[0] == key:
            return memo[1]
        x, y, vx, vy = b.x, b.y, b.vx, b.vy
        out = []
        for _ in range(n):
            x += vx
            y += vy
            vx *= d
            vy *= d
            out.append((x, y))
        path = tuple(out)
        self._path_memo = (key, path)
        return path
