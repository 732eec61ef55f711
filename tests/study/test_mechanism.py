"""The REPORT's mechanism tables (services/study/mechanism.py) on rows whose answer is known by hand."""

from __future__ import annotations

import math

from services.learning.cells import CELL_CENTRES
from services.study.mechanism import distance_bands, markdown, window_table


def _row(exp, trial, ep, passed, outcome, cell=0, max_pi="0.5", entropy="1.0"):
    return {"experiment": str(exp), "trial": str(trial), "episode": str(ep), "pass": "1" if passed else "0",
            "outcome": outcome, "kicker_cell": "" if cell is None else str(cell), "kicker_max_pi": max_pi,
            "kicker_entropy": entropy, "receiver_max_pi": "", "receiver_entropy": "2.0"}


def _cell_at(lo, hi):
    """A field cell whose centre is lo < distance to (52.5, 0) <= hi."""
    for k, (x, y) in enumerate(CELL_CENTRES[:32]):
        if lo < math.hypot(x - 52.5, y) <= hi:
            return k
    raise AssertionError((lo, hi))


def test_windows_are_the_first_and_last_quarter_of_each_trial_pooled():
    # two trials of 8 episodes: windows of 2; start all failed passes, end all goals after a pass
    rows = []
    for t in (0, 1):
        for ep in range(8):
            if ep < 2:
                rows.append(_row(1, t, ep, False, "CAPTURED_BY_DEFENSE", max_pi="0.2"))
            elif ep >= 6:
                rows.append(_row(1, t, ep, True, "GOAL" if ep == 7 else "SHOT_SAVED", max_pi="0.8"))
            else:
                rows.append(_row(1, t, ep, True, "GOAL"))
    rows.reverse()   # the log's order does not matter
    start, end = window_table(rows)
    assert (start.window, start.episodes, start.passes, start.goals) == ("start", 4, 0.0, 0.0)
    assert math.isnan(start.conversion) and start.policy[0] == 0.2
    assert (end.window, end.episodes, end.passes, end.goals, end.conversion) == ("end", 4, 1.0, 0.5, 0.5)
    assert end.policy[0] == 0.8 and math.isnan(end.policy[2]) and end.policy[3] == 2.0


def test_bands_count_received_passes_by_the_target_cells_distance():
    near, mid, far = _cell_at(0, 12.5), _cell_at(12.5, 17.5), _cell_at(17.5, 99)
    rows = [_row(3, 0, 0, True, "GOAL", near), _row(3, 0, 1, True, "SHOT_SAVED", near),
            _row(3, 0, 2, True, "SHOT_SAVED", mid), _row(3, 0, 3, False, "CAPTURED_BY_DEFENSE", far),
            _row(3, 0, 4, True, "SHOT_MISSED", far), _row(3, 0, 5, True, "GOAL", None)]
    b = distance_bands(rows)
    assert [(x.received, x.goals, x.saved) for x in b] == [(2, 0.5, 0.5), (1, 0.0, 1.0), (1, 0.0, 0.0)]
    text = "\n".join(markdown(rows))
    assert "| <= 12.5 m | 2 | 50.0% | 50.0% |" in text and "| 3 | start |" in text
