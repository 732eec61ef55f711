"""featsel's outputs are all or nothing: -o and --report together, evaluate's and sweep's files together,
never a partial file, and no directory left behind by a command that fails."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from featsel.errors import FeatselInputError
from featsel.io import default_data_dir
from featsel.outputs import OutputSet, check_output_dir

REPO = Path(__file__).resolve().parents[2]
DATA = default_data_dir()
FSIZE_LIMIT = 1024  # bytes: `ulimit -f 1`; sonar's selected columns are far larger


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def featsel(*args, preexec_fn=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "featsel.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO, env=_env(), preexec_fn=preexec_fn)


def assert_one_line_error(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def _limit_file_size(ignore_sigxfsz: bool):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (FSIZE_LIMIT, FSIZE_LIMIT))
        # SIGXFSZ ignored: the write fails with EFBIG instead of the signal killing the process
        # (CPython ignores SIGXFSZ at start-up anyway; the default case checks that it stays so)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN if ignore_sigxfsz else signal.SIG_DFL)
    return preexec


# --------------------------------------------------------------------------- select


@pytest.mark.parametrize("ignore_sigxfsz", [True, False], ids=["SIGXFSZ-ignored", "SIGXFSZ-default"])
@pytest.mark.parametrize("which", ["-o", "--report"])
def test_file_size_limit_leaves_no_partial_file(tmp_path, which, ignore_sigxfsz):
    target = tmp_path / ("out.csv" if which == "-o" else "report.json")
    # sonar: 208 rows of 3 columns, or a report of 57 removed features -- either far over 1,024 bytes
    args = ["select", DATA / "sonar.csv", "--keep", "3", which, target]
    proc = featsel(*args, preexec_fn=_limit_file_size(ignore_sigxfsz))
    assert_one_line_error(proc, str(target), "cannot write", "File too large")
    assert sorted(tmp_path.iterdir()) == []  # no partial file, no temporary


def test_file_size_limit_keeps_the_previous_output(tmp_path):
    out = tmp_path / "out.csv"
    out.write_text("previous\n")
    proc = featsel("select", DATA / "sonar.csv", "-e", "0.01", "-o", out, preexec_fn=_limit_file_size(True))
    assert_one_line_error(proc, "File too large")
    assert out.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


@pytest.mark.parametrize("where", ["missing-dir", "under-a-file"])
def test_unwritable_report_leaves_no_output(tmp_path, where):
    out = tmp_path / "out.csv"
    if where == "missing-dir":
        report = tmp_path / "no" / "such" / "report.json"
    else:
        (tmp_path / "afile").write_text("x")
        report = tmp_path / "afile" / "report.json"
    proc = featsel("select", DATA / "ecoli.csv", "-e", "0.1", "-o", out, "--report", report)
    assert_one_line_error(proc, str(report), "cannot write")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if where == "missing-dir" else ["afile"])


def test_unwritable_report_keeps_the_previous_output(tmp_path):
    out = tmp_path / "out.csv"
    out.write_text("previous\n")
    proc = featsel("select", DATA / "ecoli.csv", "-e", "0.1", "-o", out, "--report", tmp_path / "no" / "r.json")
    assert_one_line_error(proc, "cannot write")
    assert out.read_text() == "previous\n"


def test_both_outputs_written_together(tmp_path):
    out, report = tmp_path / "out.csv", tmp_path / "report.json"
    proc = featsel("select", DATA / "ecoli.csv", "-e", "0.1", "-o", out, "--report", report)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text().startswith("mcg,") and report.read_text().startswith("{")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv", "report.json"]


# --------------------------------------------------------------------------- evaluate / sweep


def _bad_data(tmp_path: Path) -> Path:
    data = tmp_path / "data"
    data.mkdir()
    lines = (DATA / "ecoli.csv").read_text().splitlines()
    (data / "tiny.csv").write_text("\n".join(lines[:6]) + "\n")
    (data / "text.csv").write_text("a,b,class\n1,x,p\n" + "2,3,q\n" * 20)
    (data / "ecoli.csv").write_text("\n".join(lines) + "\n")
    return data


EVALUATE_BAD = {
    "unknown-data-set": ["evaluate", "--datasets", "nosuch"],
    "too-few-rows": ["evaluate", "--datasets", "tiny"],
    "not-numeric": ["evaluate", "--datasets", "text"],
    "bad-protocol": ["evaluate", "--protocol", "matlab"],
    "bad-bandwidth": ["evaluate", "--bandwidth", "-1"],
    "no-data-dir": ["evaluate", "--data-dir", "/no/such/dir"],
    "sweep-unknown-data-set": ["sweep", "--dataset", "nosuch"],
    "sweep-too-few-rows": ["sweep", "--dataset", "tiny"],
    "sweep-bad-threshold": ["sweep", "--dataset", "ecoli", "--thresholds", "-1"],
    "sweep-no-data-set": ["sweep"],
}


@pytest.mark.parametrize("case", sorted(EVALUATE_BAD))
def test_evaluate_bad_input_creates_no_directory(tmp_path, case):
    data = _bad_data(tmp_path)
    out = tmp_path / "new" / "deeper"
    args = EVALUATE_BAD[case]
    if "--data-dir" not in args:
        args = [*args, "--data-dir", data]
    assert_one_line_error(featsel(*args, "--out", out))
    assert not (tmp_path / "new").exists()


def test_evaluate_out_that_cannot_be_a_directory(tmp_path):
    (tmp_path / "afile").write_text("x")
    for out in (tmp_path / "afile", tmp_path / "afile" / "sub"):
        proc = featsel("evaluate", "--data-dir", DATA, "--datasets", "ecoli", "--out", out)
        assert_one_line_error(proc, "--out")
    assert (tmp_path / "afile").read_text() == "x"


def test_sweep_that_fails_writing_leaves_no_directory(tmp_path):
    """All three files or none: a name taken by a directory fails the commit, after the work."""
    out = tmp_path / "s"
    (out / "sweep_ecoli.png").mkdir(parents=True)
    proc = featsel("sweep", "--dataset", "ecoli", "--data-dir", DATA, "--thresholds", "0.5", "--out", out)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if not ln.startswith("[featsel] ")]  # progress lines
    assert len(errors) == 1 and "sweep_ecoli.png: cannot write (Is a directory)" in errors[0], proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["sweep_ecoli.png"]  # no csv/md, no temporaries


# --------------------------------------------------------------------------- the OutputSet itself


def test_output_set_commits_all_or_nothing(tmp_path):
    with OutputSet(make_dirs=True) as out:
        out.write_text(tmp_path / "a" / "b" / "one.txt", "1")
        out.write_bytes(tmp_path / "two.bin", b"2")
    assert (tmp_path / "a" / "b" / "one.txt").read_text() == "1" and (tmp_path / "two.bin").read_bytes() == b"2"

    with pytest.raises(RuntimeError), OutputSet(make_dirs=True) as out:
        out.write_text(tmp_path / "x" / "y" / "three.txt", "3")
        out.write_text(tmp_path / "two.bin", "changed")
        raise RuntimeError("a later step fails")
    assert not (tmp_path / "x").exists()
    assert (tmp_path / "two.bin").read_bytes() == b"2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "two.bin"]


def test_output_set_without_make_dirs_refuses_a_missing_directory(tmp_path):
    with pytest.raises(FeatselInputError, match="cannot write"), OutputSet() as out:
        out.write_text(tmp_path / "missing" / "f.txt", "x")
    assert list(tmp_path.iterdir()) == []


def test_check_output_dir_creates_nothing(tmp_path):
    assert check_output_dir(tmp_path / "p" / "q") == tmp_path / "p" / "q"
    assert not (tmp_path / "p").exists()
    (tmp_path / "f").write_text("")
    with pytest.raises(FeatselInputError, match="not a directory"):
        check_output_dir(tmp_path / "f")
    with pytest.raises(FeatselInputError, match="cannot create"):
        check_output_dir(tmp_path / "f" / "sub")
