"""Small geometry helpers shared by the server and the players (rcssserver's angle convention)."""

from __future__ import annotations

import math


def norm_deg(a: float) -> float:
    """Normalise an angle in degrees to (-180, 180]."""
    if -180.0 < a <= 180.0:
        return a
    a = math.fmod(a, 360.0)
    if a > 180.0:
        a -= 360.0
    elif a <= -180.0:
        a += 360.0
    return a
