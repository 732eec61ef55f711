"""What the page draws, built from one monitor record (the look map of PROTOCOL.md).

A *frame* is a small JSON-able dict: cycle, play mode, score, the ball, the players (side, number,
position, body and head direction, stamina) and the cycle's events.  The ball's recent trail is
kept by :class:`Trail`, which restarts when the ball jumps (the trainer placed it).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from sim_server.params import ServerParams

TRAIL_LEN = 25          # ball positions kept for the trail
JUMP_M = 4.0            # a ball that moves more than this in one cycle was placed: the trail restarts
_GEOMETRY = ("pitch_length", "pitch_width", "penalty_area_length", "penalty_area_width", "goal_area_length",
             "goal_area_width", "goal_width", "stamina_max", "visible_angle_narrow", "visible_angle_normal",
             "visible_angle_wide", "simulator_step")


def _num(v: Any, default: float = 0.0) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else default


def geometry(params: dict[str, Any] | None = None) -> dict[str, float]:
    """The server parameters the page needs (pitch and areas, stamina_max, view widths), from a
    game log's header or the defaults of sim_server.params."""
    defaults = ServerParams().as_dict()
    src = params or {}
    return {k: _num(src.get(k), float(defaults[k])) for k in _GEOMETRY}


def frame(look: dict[str, Any]) -> dict[str, Any] | None:
    """A monitor record as the page's frame, or None when it is not a look map."""
    if not isinstance(look, dict) or not isinstance(look.get("cycle"), int):
        return None
    ball = look.get("ball") if isinstance(look.get("ball"), dict) else {}
    score = look.get("score") if isinstance(look.get("score"), dict) else {}
    players = []
    for p in look.get("players") or []:
        if not isinstance(p, dict):
            continue
        players.append({"id": str(p.get("id", "")), "side": str(p.get("side", "")), "unum": p.get("unum"),
                        "role": str(p.get("role", "")), "goalie": bool(p.get("goalie")),
                        "x": round(_num(p.get("x")), 3), "y": round(_num(p.get("y")), 3),
                        "body": round(_num(p.get("body")), 1), "neck": round(_num(p.get("neck")), 1),
                        "stamina": round(_num(p.get("stamina")), 1)})
    events = [{"type": str(e.get("type")), "by": e.get("by")} for e in look.get("events") or [] if isinstance(e, dict)]
    return {"t": "frame", "cycle": look["cycle"], "mode": str(look.get("mode", "")),
            "score": [int(_num(score.get("l"))), int(_num(score.get("r")))],
            "ball": [round(_num(ball.get("x")), 3), round(_num(ball.get("y")), 3),
                     round(_num(ball.get("vx")), 3), round(_num(ball.get("vy")), 3)],
            "players": players, "events": events}


class Trail:
    """The ball's last :data:`TRAIL_LEN` positions (restarted when the ball jumps)."""

    def __init__(self) -> None:
        self._xy: deque[tuple[float, float]] = deque(maxlen=TRAIL_LEN)

    def add(self, x: float, y: float) -> None:
        if self._xy and math.hypot(x - self._xy[-1][0], y - self._xy[-1][1]) > JUMP_M:
            self._xy.clear()
        self._xy.append((x, y))

    def points(self) -> list[list[float]]:
        return [[round(x, 2), round(y, 2)] for x, y in self._xy]

    def clear(self) -> None:
        self._xy.clear()
