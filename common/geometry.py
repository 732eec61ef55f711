"""Geometry shared by the server, the trainer, the learners and the players.

* :func:`norm_deg`: rcssserver's angle convention.
* :func:`dash_dir_rate`: how much of a dash's power acts at a direction off the body (the server's
  physics applies it, the players' plans predict with it).
* :class:`Pitch`: the pitch the server's parameters describe (names as in rcssserver's table,
  ``sim_server/params.py``): half length and width, the goal mouth, the penalty and goal areas of
  a goal, the ball's radius and the kickable distance.  A player builds its pitch from the
  parameters of its init reply (``services.players.world_model``); :data:`PITCH` is the pitch of the
  table's defaults, the one the trainer's placement and the learners' cells are drawn on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_server.params import ServerParams


def norm_deg(a: float) -> float:
    """Normalise an angle in degrees to (-180, 180]."""
    if -180.0 < a <= 180.0:
        return a
    if a - a != 0.0:   # inf (a sum of two untrusted 1e308 angles) or NaN: fmod would raise or give NaN
        return 0.0
    a = math.fmod(a, 360.0)
    if a > 180.0:
        a -= 360.0
    elif a <= -180.0:
        a += 360.0
    return a


def dash_dir_rate(direction: float, side: float, back: float) -> float:
    """The dash's effect at ``direction`` degrees off the body (rcssserver 19): 1 ahead, ``side``
    (``side_dash_rate``) at 90 degrees, ``back`` (``back_dash_rate``) at 180, linear in between."""
    a = abs(direction)
    if a <= 90.0:
        return side + (1.0 - side) * (1.0 - a / 90.0)
    return back - (back - side) * (1.0 - (a - 90.0) / 90.0)


@dataclass(frozen=True, slots=True)
class Area:
    """A rectangle in front of a goal, given for the goal at x > 0: ``x_min <= x <= x_max``,
    ``|y| <= half_width``.  The goal at x < 0 has its mirror image (``sign`` -1)."""

    x_min: float
    x_max: float
    half_width: float

    @property
    def depth(self) -> float:
        """How far the area reaches out from the goal line (x_max is the goal line)."""
        return self.x_max - self.x_min

    def contains(self, x: float, y: float, sign: float = 1.0) -> bool:
        """(x, y) lies in the area of the goal on the side ``sign`` (+1: x > 0, -1: x < 0)."""
        sx = sign * x
        return self.x_min <= sx <= self.x_max and abs(y) <= self.half_width


@dataclass(frozen=True, slots=True)
class Pitch:
    """The pitch of one set of server parameters (metres, rcssserver's frame: the centre spot at
    the origin, the goal lines at x = +-half_length)."""

    half_length: float       #: pitch_length / 2: the goal lines' |x|
    half_width: float        #: pitch_width / 2: the touch lines' |y|
    goal_half_width: float   #: goal_width / 2: the posts' |y| (centre of the post)
    penalty_area: Area       #: penalty_area_length deep, penalty_area_width wide
    goal_area: Area          #: goal_area_length deep, goal_area_width wide
    ball_size: float         #: the ball's radius
    kickable: float          #: player_size + ball_size + kickable_margin, centre to centre

    @classmethod
    def from_params(cls, p: ServerParams) -> Pitch:
        half = p.pitch_length / 2.0
        return cls(
            half_length=half,
            half_width=p.pitch_width / 2.0,
            goal_half_width=p.goal_width / 2.0,
            penalty_area=Area(half - p.penalty_area_length, half, p.penalty_area_width / 2.0),
            goal_area=Area(half - p.goal_area_length, half, p.goal_area_width / 2.0),
            ball_size=p.ball_size,
            kickable=p.kickable_area,
        )


#: The pitch of the parameter table's defaults (105 x 68, goal 14.02 wide, kickable 1.085).
PITCH: Pitch = Pitch.from_params(ServerParams())
