import numpy as np
import pytest

from services.learning import cells
from services.learning.cells import (
    CELL_BOUNDS,
    CELL_CENTRES,
    cell_of,
    is_goal_cell,
    offside_line,
    onside_cells,
)
from services.learning.heuristics import Situation, base_matrix, u1, u2, u3, u4, u5, u5_pair


def test_cell_grid_geometry():
    assert CELL_CENTRES.shape == (35, 2) and CELL_BOUNDS.shape == (35, 4)
    field = CELL_BOUNDS[:32]
    assert np.allclose(field[:, 1] - field[:, 0], 5.0) and np.allclose(field[:, 3] - field[:, 2], 5.0)
    assert field[:, 0].min() == 32.5 and field[:, 1].max() == 52.5
    assert field[:, 2].min() == -20.0 and field[:, 3].max() == 20.0
    goal = CELL_BOUNDS[32:]
    assert np.allclose(goal[:, 1] - goal[:, 0], 5.0) and np.allclose(goal[:, 3] - goal[:, 2], 4.5)
    assert np.all(goal[:, 0] == 52.5)
    # goal-cell centres inside the goal mouth (|y| <= 7.01)
    assert np.all(np.abs(CELL_CENTRES[32:, 1]) < 7.01)
    assert [is_goal_cell(k) for k in (0, 31, 32, 34)] == [False, False, True, True]


def test_cell_of_round_trips_centres_and_rejects_outside():
    for k in range(35):
        assert cell_of(*CELL_CENTRES[k]) == k
    assert cell_of(30.0, 0.0) is None
    assert cell_of(55.0, 10.0) is None
    assert cell_of(52.5, 20.0) == 31  # closed outer corner
    assert cell_of(52.5, 0.0) == 33  # goal line in front of the mouth belongs to the goal cell
    assert cell_of(float("nan"), 0.0) is None


def test_offside_line_and_onside_cells():
    # second-last opponent is the one at 40 (goalie at 51), ball behind
    assert offside_line([51.0, 40.0], 28.5) == 40.0
    assert offside_line([51.0, 20.0], 28.5) == 28.5
    assert offside_line([51.0], 28.5) == 28.5
    ks = onside_cells(40.0)
    assert set(ks) == set(range(16))  # columns with centre 35 and 40
    assert all(CELL_CENTRES[k, 0] <= 40.0 for k in ks)
    assert not set(onside_cells(60.0)) & set(cells.GOAL_CELLS)


def S(**kw):
    base = dict(kicker=(28.0, 0.0), receiver=(40.0, 0.0), opponents=[(50.0, 0.0), (42.0, -3.0)])
    base.update(kw)
    return Situation(**base)


def test_u1_blocked_and_free_cases():
    s = S(opponents=[(40.0, 0.0)])
    t = np.array([[45.0, 0.0], [45.0, 1.5], [35.0, 0.0], [45.0, 15.0], [39.0, 0.0]])
    # straight behind the opponent -> 2.0; small angle -> 2.0; in front of it -> 10.0 (d_k=7 < 12-2);
    # far off the line -> 10; just inside the 2 m margin (d_k = 11 >= 12 - 2) -> 2.0
    assert list(u1(s, t)) == [2.0, 2.0, 10.0, 10.0, 2.0]
    # the 15-degree threshold: target straight ahead at 20 m, the opponent nearest to it 15 m out at
    # 14.5 degrees (-> 2.0) or at 15.5 degrees (-> 10.0) from the pass direction
    target = np.array([[48.0, 0.0]])
    for deg, expected in ((14.5, 2.0), (15.5, 10.0)):
        a = np.radians(deg)
        s_ang = S(opponents=[(28.0 + 15 * np.cos(a), 15 * np.sin(a)), (0.0, 30.0)])
        assert u1(s_ang, target)[0] == expected
    assert np.all(u1(S(opponents=[]), CELL_CENTRES) == 10.0)


def test_u2_goal_mouth_and_far_cells():
    s = S()
    assert u2(s, np.array([[52.5, 0.0]]))[0] == 10.0  # 37.5 / 3.5 = 10.71 -> clipped
    assert u2(s, np.array([[55.0, 0.0]]))[0] == pytest.approx(10.0)
    assert u2(s, np.array([[35.0, 17.5]]))[0] == pytest.approx((-17.5 - 17.5 + 37.5) / 3.5)
    assert u2(s, np.array([[10.0, 10.0]]))[0] == 0.0  # negative -> clipped to 0


def test_u3_u4_u5_values():
    s = S(opponents=[(40.0, 0.0)], receiver=(45.0, 5.0))
    t = np.array([[42.5, 2.5], [70.0, 0.0]])
    assert u3(s, t) == pytest.approx([1.0, 6.0])
    assert u3(S(opponents=[(0.0, 0.0)]), np.array([[50.0, 20.0]]))[0] == 10.0  # clipped
    assert u4(s, t) == pytest.approx([(-2.5 - 2.5 + 50) / 5, (-25 - 5 + 50) / 5])
    assert u4(s, np.array([[45.0, 5.0]]))[0] == 10.0
    assert np.all(u4(S(receiver=None)) == 0.0)
    assert u5_pair((40.0, 0.0), (40.0, 0.0)) == 10.0
    assert u5_pair((35.0, -17.5), (55.0, 4.5)) == pytest.approx(max(0.0, (-20 - 22 + 50) / 5))
    assert u5([35.0, 0.0]).shape == (35,)


def test_all_heuristics_within_bounds_for_random_situations():
    rng = np.random.default_rng(3)
    for _ in range(50):
        s = Situation(kicker=rng.uniform(-60, 60, 2), receiver=rng.uniform(-60, 60, 2),
                      opponents=rng.uniform(-60, 60, (rng.integers(0, 4), 2)))
        B = base_matrix(s)
        assert B.shape == (35, 4) and B.min() >= 0.0 and B.max() <= 10.0


def test_situation_validates_input():
    with pytest.raises(ValueError):
        Situation(kicker=(float("nan"), 0.0), receiver=None)
    with pytest.raises(ValueError):
        Situation(kicker=(1.0, 2.0, 3.0), receiver=None)
