"""The pair screen's memory is bounded by a budget, whatever the shape: few rows for many columns
(which make many PDFs alike) once took 4.1 GB and 102 s for 10,000 columns x 40 rows."""

from __future__ import annotations

import resource
import subprocess
import sys
import warnings

import numpy as np
import pytest

from featsel.errors import FeatselWarning
from featsel.selector import DistributionSelector
from tests.conftest import REPO, child_env

WIDE = """
import resource, sys, warnings
import numpy as np
from featsel.selector import DistributionSelector
X = np.random.default_rng(0).normal(size=(40, 10_000))
warnings.simplefilter("ignore")
s = DistributionSelector(threshold=0.01, memory_budget=sys.argv[1]).fit(X)
print(int(s.get_support().sum()), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
"""


def test_ten_thousand_columns_of_forty_rows_stay_under_the_budget():
    r = subprocess.run([sys.executable, "-c", WIDE, "256M"], cwd=REPO, env=child_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    kept, peak_mb = map(int, r.stdout.split())
    assert 0 < kept < 10_000
    assert peak_mb < 1024, f"peak RSS {peak_mb} MB"


def test_a_small_budget_gives_the_same_selection():
    X = np.random.default_rng(1).normal(size=(40, 1500))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FeatselWarning)
        small = DistributionSelector(threshold=0.01, memory_budget="1M").fit(X).get_support()
        big = DistributionSelector(threshold=0.01, memory_budget="1G").fit(X).get_support()
    assert (small == big).all()


def test_too_few_rows_for_the_columns_warns():
    X = np.random.default_rng(2).normal(size=(40, 10_000))
    with pytest.warns(FeatselWarning, match="too few rows"):
        DistributionSelector(threshold=0.01).fit(X)


def test_a_bad_budget_is_one_line_and_exit_2(tmp_path):
    data = tmp_path / "d.csv"
    data.write_text("a,b,class\n1,2,x\n3,4,y\n5,6,x\n")
    r = subprocess.run([sys.executable, "-m", "featsel.cli", "select", str(data), "--keep", "1", "--memory-budget",
                        "lots"], cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss > 0
