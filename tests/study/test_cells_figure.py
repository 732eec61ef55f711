"""cells.png: where the learners aim in the first and the last 200 episodes, per experiment."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from services.run_config import RunConfig, StudyConfig
from services.study.analysis import load_episodes
from services.study.figures import cells_figure, chosen_cells
from services.study.report import write_outputs
from services.trainer.trainer import COLUMNS


def converging_log(path: Path, n: int = 500, trials: int = 2, exps=(1, 3)) -> Path:
    """Episodes whose kicker aims anywhere at first and at cell 20 (receiver: 12) at the end."""
    rng = np.random.default_rng(5)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for exp in exps:
            for t in range(trials):
                for ep in range(n):
                    late = ep >= n - 200
                    kc = 20 if late else int(rng.integers(0, 35))
                    rc = 12 if late else int(rng.integers(0, 35))
                    w.writerow({"experiment": exp, "trial": t, "episode": ep, "kicker_cell": kc, "receiver_cell": rc,
                                "outcome": "X", "pass": 0, "shot": 0, "reward": -30, "cycles": 20,
                                **{f"wk{j}": 20.0 for j in range(1, 5)}, **{f"wr{j}": 20.0 for j in range(1, 5)}})
    return path


def test_chosen_cells_windows_show_the_convergence(tmp_path):
    data = load_episodes(converging_log(tmp_path / "episodes.csv"))
    (first_label, first), (last_label, last) = chosen_cells(data[1], "kicker")
    assert (first_label, last_label) == ("episodes 1-200", "episodes 301-500")
    assert abs(first.sum() - 1) < 1e-9 and abs(last.sum() - 1) < 1e-9
    assert last[20] == 1.0 and first.max() < 0.2
    assert chosen_cells(data[3], "receiver")[1][1][12] == 1.0


def test_cells_png_one_row_per_experiment(tmp_path):
    data = load_episodes(converging_log(tmp_path / "episodes.csv"))
    cells_figure(data, tmp_path / "cells.png")
    img = mpimg.imread(tmp_path / "cells.png")
    h, w = img.shape[:2]
    assert w == 1100 and h == 100 * (4.3 * 2 + 0.5)
    assert img[..., :3].std() > 0.05   # not a blank picture


def test_the_report_writes_cells_png(tmp_path):
    converging_log(tmp_path / "episodes.csv", n=120, trials=2, exps=(1, 2, 3, 4))
    cfg = StudyConfig(out=tmp_path, trials=2, jobs=1, run=RunConfig(episodes=120, seed=1))
    report = write_outputs(cfg, 1.0)
    assert (tmp_path / "cells.png").is_file()
    assert "![cells](cells.png)" in report.read_text()
