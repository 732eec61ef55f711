"""The `featsel select` CLI through a real subprocess: outputs, report, and every bad-input path."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from featsel.io import default_data_dir, load_dataset, read_table

REPO = Path(__file__).resolve().parents[2]
DATA = default_data_dir()


def run(*args, cwd=None, env_extra=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "featsel.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=60, cwd=cwd or REPO, env=env)


def assert_one_line_error(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_select_writes_columns_and_report(tmp_path):
    out, rep = tmp_path / "out.csv", tmp_path / "rep.json"
    proc = run("select", DATA / "sonar.csv", "--keep", "14", "-o", out, "--report", rep)
    assert proc.returncode == 0, proc.stderr
    assert "kept 14 of 60 features" in proc.stderr
    rows = list(csv.reader(out.open()))
    assert len(rows) == 209 and rows[0][-1] == "class" and len(rows[0]) == 15
    src = list(csv.reader((DATA / "sonar.csv").open()))
    col = {name: k for k, name in enumerate(src[0])}
    # original strings copied unchanged, row order kept
    for r in (1, 100, 208):
        assert rows[r] == [src[r][col[name]] for name in rows[0]]
    report = json.loads(rep.read_text())
    assert report["n_kept"] == 14 and report["target"] == "class"
    assert [k["name"] for k in report["kept"]] == rows[0][:-1]
    removed = report["removed"]
    assert len(removed) == 46 and [r["order"] for r in removed] == list(range(1, 47))
    assert all(r["reason"] == "similar" and r["counter"] >= 1 and r["similar_to"] for r in removed)
    assert "threshold" not in report["params"] and report["params"]["n_keep"] == 14


def test_select_threshold_to_stdout_and_constant_reason(tmp_path):
    rep = tmp_path / "r.json"
    proc = run("select", DATA / "ionosphere.csv", "--threshold", "0.024", "--report", rep)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 352 and lines[0].split(",")[-1] == "class"
    assert len(lines[0].split(",")) == 13  # the paper's 12 + class
    report = json.loads(rep.read_text())
    assert report["removed"][0]["name"] == "f2" and report["removed"][0]["reason"] == "constant"


def test_select_bare_name_from_data_dir_and_per_class(tmp_path):
    out = tmp_path / "o.csv"
    proc = run("select", "ecoli", "--data-dir", DATA, "--keep", "6", "--per-class", "-o", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len(next(csv.reader(out.open()))) == 7


def test_select_arff_input_same_result_as_csv(tmp_path):
    X, y, names = load_dataset("ecoli")
    arff = tmp_path / "ecoli.arff"
    lines = ["% ecoli as ARFF", "@relation ecoli"]
    lines += [f"@attribute {n} numeric" for n in names]
    lines += ["@attribute class {cp,im,pp,imU,om,omL,imL,imS}", "@data"]
    raw = list(csv.reader((DATA / "ecoli.csv").open()))[1:]
    lines += [",".join(r) for r in raw]
    arff.write_text("\n".join(lines) + "\n")
    t = read_table(arff)
    np.testing.assert_array_equal(t.X, X)
    assert t.target_name == "class" and list(t.y) == list(y)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run("select", arff, "-e", "0.1", "-o", a).returncode == 0
    assert run("select", DATA / "ecoli.csv", "-e", "0.1", "-o", b).returncode == 0
    assert a.read_text() == b.read_text()
    assert len(next(csv.reader(a.open()))) == 7


def test_target_rules(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("a,b,lab\n1,2,x\n2,5,y\n3,1,x\n")
    # no 'class' column: every column is a feature, and 'lab' is not numeric
    assert_one_line_error(run("select", f, "-e", "0.1"), "column 'lab' is not numeric")
    proc = run("select", f, "-e", "0.1", "--target", "lab")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0].endswith(",lab")


# ----------------------------------------------------------------- bad input: one line, exit 2


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "name, text, needles",
    [
        ("bad.csv", 'a,b,class\n1,2,x\n3,"4\n', ["unparsable CSV"]),
        ("ragged.csv", "a,b,class\n1,2,x\n3,4\n", ["unparsable CSV", "data row 2"]),
        ("text.csv", "a,b,class\n1,2,x\n3,abc,y\n", ["column 'b' is not numeric", "abc"]),
        ("nan.csv", "a,b,class\n1,2,x\n3,nan,y\n", ["NaN value in column 'b'"]),
        ("inf.csv", "a,b,class\n1,2,x\n3,-inf,y\n", ["infinite value in column 'b'"]),
        ("empty_cell.csv", "a,b,class\n1,,x\n3,4,y\n", ["missing value in column 'b'"]),
        ("onerow.csv", "a,b,class\n1,2,x\n", ["need at least 2 data rows, got 1"]),
        ("onefeat.csv", "a,class\n1,x\n2,y\n", ["need at least 2 feature columns, got 1"]),
        ("const.csv", "a,b,class\n1,2,x\n1,2,y\n1,2,x\n", ["all 2 features are constant"]),
        ("empty.csv", "", ["empty file"]),
        ("semi.csv", "a;b;class\n1;2;x\n3;4;y\n", ["only 1 column", "semicolons"]),
        ("bad.arff", "@relation r\n@attribute a numeric\n@attribute b numeric\n@data\n1,2\n3\n", ["unparsable ARFF"]),
        ("nodata.arff", "@relation r\n@attribute a numeric\n@attribute b numeric\n", ["unparsable ARFF", "@data"]),
        ("type.arff", "@relation r\n@attribute a numeric\n@attribute b string\n@attribute class {x}\n@data\n1,s,x\n2,t,x\n",
         ["attribute 'b' is string"]),
        ("q.arff", "@relation r\n@attribute a numeric\n@attribute b numeric\n@data\n1,?\n2,3\n", ["missing value in column 'b'"]),
        ("sparse.arff", "@relation r\n@attribute a numeric\n@attribute b numeric\n@data\n{0 1}\n", ["sparse ARFF"]),
        ("nominal.arff", "@relation r\n@attribute a numeric\n@attribute b numeric\n@attribute class {x,y}\n@data\n1,2,z\n2,3,x\n",
         ["'z'", "not one of its declared nominal values"]),
    ],
)
def test_bad_files(tmp_path, name, text, needles):
    assert_one_line_error(run("select", _write(tmp_path, name, text), "-e", "0.01"), *needles)


def test_missing_file_and_directory(tmp_path):
    assert_one_line_error(run("select", tmp_path / "nope.csv", "-e", "0.1"), "nope.csv: no such file")
    assert_one_line_error(run("select", tmp_path, "-e", "0.1"), "is a directory")


def test_binary_file(tmp_path):
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\x89PNG\x00\x01\xff\xfe")
    assert_one_line_error(run("select", p, "-e", "0.1"), "not a text file")


def test_unknown_target():
    assert_one_line_error(run("select", DATA / "sonar.csv", "-e", "0.1", "--target", "label"),
                          "unknown target column 'label'")


@pytest.mark.parametrize(
    "args, needles",
    [
        (["--threshold", "-0.5"], ["threshold must be a finite number >= 0", "-0.5"]),
        (["--threshold", "inf"], ["threshold must be a finite number >= 0"]),
        (["--threshold", "abc"], ["--threshold", "invalid float value"]),
        (["--keep", "0"], ["n_keep must be at least 1"]),
        (["--keep", "61"], ["n_keep=61 exceeds the number of features (60)"]),
        (["--keep", "1.5"], ["n_keep must be an int >= 1 or a float in (0, 1]"]),
        (["--keep", "x"], ["--keep must be an int"]),
        (["--threshold", "0.1", "--keep", "3"], ["not allowed with argument"]),
        ([], ["one of the arguments --threshold/-e --keep/-k is required"]),
        (["-e", "0.1", "--bandwidth", "-1"], ["bandwidth must be"]),
        (["-e", "0.1", "--grid-size", "1"], ["grid_size must be an int >= 2"]),
        (["-e", "0.1", "--removal", "greedy"], ["invalid choice: 'greedy'"]),
    ],
)
def test_bad_parameters(args, needles):
    assert_one_line_error(run("select", DATA / "sonar.csv", *args), *needles)


def test_per_class_needs_a_target(tmp_path):
    f = _write(tmp_path, "n.csv", "a,b\n1,2\n2,5\n3,1\n")
    assert_one_line_error(run("select", f, "-e", "0.1", "--per-class"), "--per-class needs a target column")


def test_unwritable_output(tmp_path):
    assert_one_line_error(run("select", DATA / "ecoli.csv", "-e", "0.1", "-o", tmp_path / "no" / "o.csv"),
                          "cannot write")


def test_no_subcommand_and_unknown_subcommand():
    assert_one_line_error(run(), "required")
    assert_one_line_error(run("frobnicate"), "invalid choice")


def test_default_data_dir_env_override(tmp_path, monkeypatch):
    monkeypatch.setenv("FEATSEL_DATA_DIR", str(tmp_path))
    assert default_data_dir() == tmp_path
    monkeypatch.delenv("FEATSEL_DATA_DIR")
    assert (default_data_dir() / "sonar.csv").is_file()


def test_select_works_when_featsel_evaluate_is_missing(monkeypatch, capsys, tmp_path):
    import featsel
    from featsel import cli

    monkeypatch.setitem(sys.modules, "featsel.evaluate", None)  # import now raises ImportError
    monkeypatch.delattr(featsel, "evaluate", raising=False)  # (set if another test imported it)
    parser = cli.build_parser()
    assert {"select", "evaluate", "sweep"} <= set(parser._subparsers._group_actions[0].choices)
    assert cli.main(["evaluate", "--anything"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "evaluate subcommand is unavailable" in err[0]
    out = tmp_path / "o.csv"
    assert cli.main(["select", str(DATA / "ecoli.csv"), "-e", "0.1", "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0] == "mcg,gvh,lip,chg,aac,alm1,class"


def test_evaluate_is_registered_when_present():
    proc = run("--help")
    assert proc.returncode == 0 and "select" in proc.stdout and "evaluate" in proc.stdout
