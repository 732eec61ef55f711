"""What each player perceives, after rcssserver 19's synch-see visual sender and its audio rules.

The functions build the PROTOCOL.md wire maps (``sense``, ``look``) directly as plain dicts, the exact
shape ``common.protocol.Sense.to_wire()`` / ``Look.to_wire()`` produce, because this runs for every
player every cycle on the lockstep's critical path (the tests decode them with common.protocol).

Schedule (synch see, protocol >= 18): a sense goes out every cycle with ``self`` and ``hear``; ``ball``
and ``players`` are filled only on the cycles the player sees: narrow view (60 deg) every cycle,
normal (120 deg) every 2nd, wide (180 deg) every 3rd, counted from the cycle the width was set
(``Player.view_since``): the player sees on cycle t when ``(t - view_since) % interval == 0``.

Seen: anything inside the view cone (half of the width to each side of the head) within
``max_observation_length``, and anything within ``visible_distance`` in any direction (outside the
cone without identity or velocity, like rcssserver's close ``(B)``/``(P)`` objects).  Distances are
quantised on the log scale (``quantize_step``) then to 0.1 m; directions are whole degrees relative to
the head (body + neck); ``players[].body`` is the seen player's body direction relative to the
observer's head, whole degrees, sent only with its unum (as rcssserver's body_dir).  The unum fades
between ``unum_far_length`` and ``unum_too_far_length`` (omitted with probability (d-far)/(too_far-far)),
the side between ``team_far_length`` and ``team_too_far_length`` (the pitch diagonal: always shown),
the ball's ``dist_chg``/``dir_chg`` between ``ball_vel_far_length`` and ``ball_vel_too_far_length``.
"""

from __future__ import annotations

import math
import random
from typing import Any

from sim_server.params import ServerParams
from sim_server.physics import Player, World

_RAD = 180.0 / math.pi
_EPS = 1e-10
_hypot, _atan2, _log, _exp, _fmod = math.hypot, math.atan2, math.log, math.exp, math.fmod


def quantize_dist(d: float, qstep: float) -> float:
    """``q(exp(q(ln d, qstep)), 0.1)``: the observed distance of a ball or player."""
    return round(round(math.exp(round(math.log(d + _EPS) / qstep) * qstep) / 0.1) * 0.1, 1)


def fade_probability(d: float, far: float, too_far: float) -> float:
    """Probability that a detail is omitted at distance d: 0 below far, 1 beyond too_far."""
    if d <= far:
        return 0.0
    if d >= too_far or too_far <= far:
        return 1.0
    return (d - far) / (too_far - far)


def _shown(rng: random.Random, d: float, far: float, too_far: float) -> bool:
    """Whether a detail that fades between ``far`` and ``too_far`` is shown at distance d (no
    random draw where the answer is certain)."""
    if d <= far:
        return True
    return rng.random() >= fade_probability(d, far, too_far)


class Perception:
    """Builds senses and looks; holds the parameters and the (seeded) random generator."""

    def __init__(self, params: ServerParams, rng: random.Random) -> None:
        self.p = params
        self.rng = rng
        views = ("narrow", "normal", "wide")
        self._half_cone = {v: params.visible_angle_for(v) / 2.0 for v in views}
        self._interval = {v: params.see_interval_for(v) for v in views}
        # the parameters of the hot paths, read once (ServerParams is read-only)
        self._self_noise = (params.self_pos_noise, params.self_dir_noise)
        self._see = (params.visible_distance, params.max_observation_length, params.quantize_step,
                     params.ball_vel_far_length, params.ball_vel_too_far_length, params.team_far_length,
                     params.team_too_far_length, params.unum_far_length, params.unum_too_far_length)
        #: the denominators of fade_probability, (too_far - far), for see_wire's inlined copy
        self._spans = (params.ball_vel_too_far_length - params.ball_vel_far_length,
                       params.team_too_far_length - params.team_far_length,
                       params.unum_too_far_length - params.unum_far_length)
        #: quantize_dist(d) is a function of m = round(ln(d + eps) / quantize_step) alone: m -> result
        #: (a few hundred entries at most; the chain of exp and two rounds is the dearest part of a see)
        self._qdist: dict[int, float] = {}

    def sees(self, pl: Player, cycle: int) -> bool:
        """Whether ``pl`` sees on ``cycle`` (see the module docstring for the schedule)."""
        return (cycle - pl.view_since) % self._interval[pl.view] == 0

    # ---- self ----------------------------------------------------------------------------
    def self_wire(self, pl: Player) -> dict[str, Any]:
        x, y, body, speed, speed_dir = self.self_state(pl)
        return {"x": x, "y": y, "body": body, "neck": pl.neck, "stamina": pl.stamina, "effort": pl.effort,
                "speed": speed, "speed_dir": speed_dir, "view": pl.view}

    def self_state(self, pl: Player) -> tuple[float, float, float, float, float]:
        """The noisy parts of ``self``: x, y, body (the random draws), speed, speed_dir; the rest of
        :meth:`self_wire` is the player's own neck, stamina, effort and view."""
        x, y, body = pl.x, pl.y, pl.body
        pos_noise, dir_noise = self._self_noise
        if pos_noise > 0.0:  # U(-n, n), written out: random.uniform costs a Python call each
            rand = self.rng.random
            x += (2.0 * rand() - 1.0) * pos_noise
            y += (2.0 * rand() - 1.0) * pos_noise
        if dir_noise > 0.0:
            body += (2.0 * self.rng.random() - 1.0) * dir_noise
            if body > 180.0:
                body -= 360.0
            elif body <= -180.0:
                body += 360.0
        vx, vy = pl.vx, pl.vy
        speed = _hypot(vx, vy)
        return x, y, body, speed, _atan2(vy, vx) * _RAD if speed > 0.0 else 0.0

    # ---- vision --------------------------------------------------------------------------
    def see_wire(self, pl: Player, w: World) -> tuple[dict | None, list[dict]]:
        """The ball (or None) and the players this player sees now.

        Runs for every seeing player every cycle on the lockstep's critical path, so
        :func:`quantize_dist`, :func:`_shown`, :func:`fade_probability` and :func:`_rel_dir` are
        written out inline (same operations, same random draws in the same order).  The fade is
        only drawn for d > far, where fade_probability is 1.0 for d >= too_far (too_far <= far
        included) and (d - far) / (too_far - far) otherwise."""
        rand = self.rng.random
        close, far_max, qstep, bv_far, bv_too, team_far, team_too, unum_far, unum_too = self._see
        bv_span, team_span, unum_span = self._spans
        head = pl.body + pl.neck
        half_cone = self._half_cone[pl.view]
        hypot, atan2, log, exp, fmod = _hypot, _atan2, _log, _exp, _fmod
        qcache = self._qdist
        px, py = pl.x, pl.y
        b = w.ball
        ball = None
        dx, dy = b.x - px, b.y - py
        d = hypot(dx, dy)
        if d <= far_max:
            rel = atan2(dy, dx) * _RAD - head
            if rel > 180.0:   # _rel_dir
                rel = fmod(rel + 180.0, 360.0) - 180.0
            elif rel <= -180.0:
                rel = 180.0 - fmod(180.0 - rel, 360.0)
            in_cone = abs(rel) <= half_cone
            if in_cone or d <= close:
                m = round(log(d + _EPS) / qstep)  # quantize_dist, whose result depends on m only
                qd = qcache.get(m)
                if qd is None:
                    qd = qcache[m] = round(round(exp(m * qstep) / 0.1) * 0.1, 1)
                ball = {"dist": qd, "dir": round(rel)}
                if in_cone and d > 0.0 and (d <= bv_far or rand() >= (1.0 if d >= bv_too else (d - bv_far) / bv_span)):
                    rvx, rvy = b.vx - pl.vx, b.vy - pl.vy
                    ex, ey = dx / d, dy / d
                    ball["dist_chg"] = qd * (round((rvx * ex + rvy * ey) / d / 0.02) * 0.02)
                    ball["dir_chg"] = round((rvy * ex - rvx * ey) / d * _RAD / 0.1) * 0.1
        seen = []
        for o in w.players.values():
            if o is pl:
                continue
            dx, dy = o.x - px, o.y - py
            d = hypot(dx, dy)
            if d > far_max:
                continue
            rel = atan2(dy, dx) * _RAD - head
            if rel > 180.0:   # _rel_dir
                rel = fmod(rel + 180.0, 360.0) - 180.0
            elif rel <= -180.0:
                rel = 180.0 - fmod(180.0 - rel, 360.0)
            in_cone = abs(rel) <= half_cone
            if not in_cone and d > close:
                continue
            m = round(log(d + _EPS) / qstep)
            qd = qcache.get(m)
            if qd is None:
                qd = qcache[m] = round(round(exp(m * qstep) / 0.1) * 0.1, 1)
            # one literal per outcome, keys in the order of the fading: goalie, dist, dir, side, unum, body
            if in_cone and (d <= team_far or rand() >= (1.0 if d >= team_too else (d - team_far) / team_span)):
                if d <= unum_far or rand() >= (1.0 if d >= unum_too else (d - unum_far) / unum_span):
                    rel_body = o.body - head
                    if rel_body > 180.0:   # _rel_dir
                        rel_body = fmod(rel_body + 180.0, 360.0) - 180.0
                    elif rel_body <= -180.0:
                        rel_body = 180.0 - fmod(180.0 - rel_body, 360.0)
                    entry = {"goalie": o.goalie, "dist": qd, "dir": round(rel), "side": o.side, "unum": o.unum,
                             "body": round(rel_body)}
                else:
                    entry = {"goalie": o.goalie, "dist": qd, "dir": round(rel), "side": o.side}
            else:
                entry = {"goalie": False, "dist": qd, "dir": round(rel)}
            seen.append(entry)
        return ball, seen

    # ---- hearing -------------------------------------------------------------------------
    def hear_wire(self, pl: Player, w: World, says: list[tuple[str, int, str]],
                  common: list[dict]) -> list[dict]:
        """What ``pl`` hears of this step's player says (speaker id, cycle, msg), after the
        messages everybody hears (``common``: trainer and referee).  Its own say is echoed; of the
        others at most ``hear_max`` a team, within ``audio_cut_dist``, chosen at random."""
        heard = list(common)
        if not says:
            return heard
        p = self.p
        ours, theirs = [], []
        for sid, cyc, msg in says:
            if sid == pl.id:
                heard.append({"from": sid, "cycle": cyc, "msg": msg})
                continue
            sp = w.players.get(sid)
            if sp is None or math.hypot(sp.x - pl.x, sp.y - pl.y) > p.audio_cut_dist:
                continue
            (ours if sp.side == pl.side else theirs).append({"from": sid, "cycle": cyc, "msg": msg})
        limit = max(0, p.hear_max)
        for group in (ours, theirs):
            if len(group) > limit:
                group = self.rng.sample(group, limit)
            heard.extend(group)
        return heard

    # ---- exact state -----------------------------------------------------------------------
    @staticmethod
    def player_states(w: World) -> list[dict[str, Any]]:
        return [{"id": pl.id, "side": pl.side, "unum": pl.unum, "role": pl.role, "goalie": pl.goalie,
                 "x": pl.x, "y": pl.y, "vx": pl.vx, "vy": pl.vy, "body": pl.body, "neck": pl.neck,
                 "stamina": pl.stamina} for pl in w.players.values()]

    @staticmethod
    def ball_state(w: World) -> dict[str, float]:
        b = w.ball
        return {"x": b.x, "y": b.y, "vx": b.vx, "vy": b.vy}


def _rel_dir(a: float) -> float:
    if a > 180.0:
        a = math.fmod(a + 180.0, 360.0) - 180.0
    elif a <= -180.0:
        a = 180.0 - math.fmod(180.0 - a, 360.0)
    return a
