"""The 35 target cells of the free-kick task (the action set A_cell of the paper).

Geometry (metres, rcssserver frame: the opponent goal line is x = +52.5, y along the goal line)
---------------------------------------------------------------------------------------------
* Field cells, k = 0..31: 4 columns in x times 8 rows in y, each 5 m x 5 m.
  Column c = 0..3 covers x in [32.5 + 5c, 37.5 + 5c] (c = 3 touches the goal line x = 52.5),
  row r = 0..7 covers y in [-20 + 5r, -15 + 5r].  Index k = 8*c + r, so k grows with x, then y.
* Goal cells, k = 32, 33, 34: inside the goal net behind the goal mouth, 5 m deep in x
  (x in [52.5, 57.5], centre x = 55.0) and 4.5 m wide in y, three rows centred on y = 0:
  y in [-6.75, -2.25], [-2.25, 2.25], [2.25, 6.75].  Together they span 13.5 m of the 14.02 m
  goal mouth (|y| <= 7.01), so every goal-cell centre (y = -4.5, 0, +4.5) lies well inside the
  posts and a kick aimed at one is a direct shot.  (The real net is only 2.44 m deep; the cells
  are aiming targets, not places a player goes to.)

Offside (rcssserver ``OffsideRef``): an attacker is offside when it is beyond
max(second-last opponent x, ball x) in the opponents' half.  The helpers below return that line
and which cells are onside; a cell counts as onside when its *centre* is at or behind the line.
"""

from __future__ import annotations

import numpy as np

from common.geometry import PITCH

GOAL_MOUTH_CENTRE = (PITCH.half_length, 0.0)   # the goal line x = 52.5 of the table's default pitch

N_COLUMNS = 4
N_ROWS = 8
CELL_SIZE = 5.0
N_FIELD_CELLS = N_COLUMNS * N_ROWS  # 32
N_GOAL_CELLS = 3
N_CELLS = N_FIELD_CELLS + N_GOAL_CELLS  # 35
GOAL_CELL_DEPTH = 5.0
GOAL_CELL_WIDTH = 4.5


def _build_bounds() -> np.ndarray:
    rows = []
    for c in range(N_COLUMNS):
        x0 = PITCH.half_length - CELL_SIZE * N_COLUMNS + CELL_SIZE * c
        for r in range(N_ROWS):
            y0 = -20.0 + CELL_SIZE * r
            rows.append((x0, x0 + CELL_SIZE, y0, y0 + CELL_SIZE))
    for g in range(N_GOAL_CELLS):
        y0 = -1.5 * GOAL_CELL_WIDTH + GOAL_CELL_WIDTH * g
        rows.append((PITCH.half_length, PITCH.half_length + GOAL_CELL_DEPTH, y0, y0 + GOAL_CELL_WIDTH))
    out = np.array(rows, dtype=float)
    out.setflags(write=False)
    return out


#: (35, 4) array of cell bounds: x_min, x_max, y_min, y_max.
CELL_BOUNDS: np.ndarray = _build_bounds()
#: (35, 2) array of cell centres (x, y): the actions of the paper.
CELL_CENTRES: np.ndarray = np.column_stack(
    ((CELL_BOUNDS[:, 0] + CELL_BOUNDS[:, 1]) / 2.0, (CELL_BOUNDS[:, 2] + CELL_BOUNDS[:, 3]) / 2.0)
)
CELL_CENTRES.setflags(write=False)
#: indices of the three goal cells.
GOAL_CELLS: tuple[int, ...] = tuple(range(N_FIELD_CELLS, N_CELLS))
FIELD_CELLS: tuple[int, ...] = tuple(range(N_FIELD_CELLS))


def is_goal_cell(k: int) -> bool:
    """True for the three cells inside the goal net (a kick there is a direct shot)."""
    return N_FIELD_CELLS <= int(k) < N_CELLS


def cell_centre(k: int) -> tuple[float, float]:
    """Centre (x, y) of cell k; raises ValueError outside 0..34."""
    k = int(k)
    if not 0 <= k < N_CELLS:
        raise ValueError(f"cell index {k} outside 0..{N_CELLS - 1}")
    return float(CELL_CENTRES[k, 0]), float(CELL_CENTRES[k, 1])


def cell_of(x: float, y: float) -> int | None:
    """The cell containing point (x, y), or None when it lies in no cell.

    Cells are half-open, [x_min, x_max) x [y_min, y_max), except that the outer edges of the grid
    (x = 57.5, y = +20 for field cells, y = +6.75 for goal cells) belong to the last cell, so every
    point of the closed union maps to exactly one cell.  The goal line x = 52.5 belongs to the goal
    cells where they exist (|y| < 6.75), otherwise to the last field column.
    """
    if not (np.isfinite(x) and np.isfinite(y)):
        return None
    b = CELL_BOUNDS
    for k in GOAL_CELLS + FIELD_CELLS:
        x0, x1, y0, y1 = b[k]
        top = y1 == (6.75 if is_goal_cell(k) else 20.0)
        right = x1 == (PITCH.half_length + GOAL_CELL_DEPTH if is_goal_cell(k) else PITCH.half_length)
        if (x0 <= x < x1 or (right and x == x1)) and (y0 <= y < y1 or (top and y == y1)):
            return k
    return None


def offside_line(opponent_xs, ball_x: float) -> float:
    """x of the offside line for the attackers of side l (attacking +x).

    max(second-last opponent x, ball x, 0): the second-last opponent is the second largest x among
    the opponents (usually the field player in front of the goalie).  With fewer than two opponents
    there is no second-last one and only the ball and the halfway line count.
    """
    xs = sorted((float(v) for v in opponent_xs), reverse=True)
    line = max(float(ball_x), 0.0)
    if len(xs) >= 2:
        line = max(line, xs[1])
    return line


def is_offside(x: float, line: float) -> bool:
    """True when an attacker at x is beyond the offside line (strictly)."""
    return float(x) > float(line)


def onside_cells(line: float, include_goal: bool = False) -> np.ndarray:
    """Indices of the cells whose centre is not beyond the offside line."""
    ks = np.flatnonzero(CELL_CENTRES[:, 0] <= line)
    if not include_goal:
        ks = ks[ks < N_FIELD_CELLS]
    return ks
