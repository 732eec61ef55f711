"""The real `featsel evaluate` / `featsel sweep` CLI (subprocess) on small runs."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from featsel.evaluate import CSV_COLUMNS, METHODS, PAPER

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _featsel(*args, timeout=90):
    return subprocess.run([sys.executable, "-m", "featsel.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_evaluate_writes_csv_markdown_and_figure(tmp_path, shared_datasets):
    out = tmp_path / "out"
    proc = _featsel("evaluate", "--data-dir", str(shared_datasets), "--datasets", "ecoli", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "ecoli CFS" in proc.stderr  # progress on stderr
    with open(out / "results.csv", newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    assert header == CSV_COLUMNS
    assert [r[1] for r in rows] == METHODS
    by = {r[1]: dict(zip(header, r, strict=True)) for r in rows}
    assert by["Baseline"]["selected"] == "1 2 3 4 5 6 7"
    assert by["CFS"]["selected"] == "1 2 3 5 6 7"  # Weka's CfsSubsetEval on ecoli
    for r in by.values():
        assert len(r["selected"].split()) == int(r["n_selected"])
        assert 0.0 <= float(r["nb_f1"]) <= 1.0 and 0.0 <= float(r["knn_auc"]) <= 1.0
    assert float(by["Baseline"]["nb_f1"]) == pytest.approx(PAPER["ecoli"]["Baseline"][1], abs=5e-4)
    md = (out / "results.md").read_text()
    assert "once on the full data" in md and "0.854 (0.854)" in md and "epsilon" in md
    assert (out / "fig1.png").read_bytes()[:8] == PNG_MAGIC


def test_evaluate_select_in_fold_sklearn(tmp_path, shared_datasets):
    out = tmp_path / "f"
    proc = _featsel("evaluate", "--data-dir", str(shared_datasets), "--datasets", "ecoli", "--protocol",
                    "sklearn", "--select-in-fold", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    md = (out / "results.md").read_text()
    assert "--select-in-fold" in md and "scikit-learn" in md
    rows = list(csv.DictReader(open(out / "results.csv", newline="")))
    assert len(rows) == len(METHODS)


def test_sweep_table_and_plot(tmp_path, shared_datasets):
    out = tmp_path / "s"
    proc = _featsel("sweep", "--dataset", "ecoli", "--data-dir", str(shared_datasets), "--thresholds", "0",
                    "0.5", "100", "--tie-breaks", "last", "first", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(out / "sweep_ecoli.csv", newline="")))
    assert len(rows) == 3 * 2 * 3
    assert {r["removal"] for r in rows} == {"recount", "static", "pairwise"}
    assert {r["tie_break"] for r in rows} == {"last", "first"}
    kept = {(r["removal"], float(r["epsilon"])): int(r["n_selected"]) for r in rows}
    assert all(kept[(rule, 0.0)] == 7 for rule in ("recount", "static", "pairwise"))
    assert all(kept[(rule, 100.0)] == 1 for rule in ("recount", "static", "pairwise"))  # every pair similar
    assert (out / "sweep_ecoli.md").read_text().startswith("# featsel sweep: ecoli")
    assert (out / "sweep_ecoli.png").read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize("args,needle", [
    (["evaluate", "--datasets", "nosuch"], "nosuch"),
    (["evaluate", "--protocol", "matlab"], "--protocol"),
    (["evaluate", "--data-dir", "/no/such/dir"], "/no/such/dir"),
    (["sweep", "--dataset", "ecoli", "--thresholds", "-1"], "--thresholds"),
    (["sweep", "--dataset", "ecoli", "--thresholds", "abc"], "abc"),
    (["sweep"], "--dataset"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, shared_datasets, args, needle):
    if "--data-dir" not in args:
        args = [*args, "--data-dir", str(shared_datasets)]
    proc = _featsel(*args, "--out", str(tmp_path / "x"), timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_evaluate_other_data_set_and_too_small_one(tmp_path, shared_datasets):
    lines = (shared_datasets / "ecoli.csv").read_text().splitlines()
    data = tmp_path / "data"
    data.mkdir()
    (data / "mini.csv").write_text("\n".join([lines[0], *lines[1::3]]) + "\n")
    (data / "tiny.csv").write_text("\n".join(lines[:6]) + "\n")
    proc = _featsel("evaluate", "--data-dir", str(data), "--datasets", "mini", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / "o" / "results.csv", newline="")))
    by = {r["method"]: r for r in rows}
    assert by["SFS-entropy"]["n_selected"] == by["Proposed"]["n_selected"]
    proc = _featsel("evaluate", "--data-dir", str(data), "--datasets", "tiny", "--out", str(tmp_path / "o2"))
    assert proc.returncode == 2
    expected = "featsel: error: tiny: 5 rows, 10-fold cross-validation needs at least 10"
    assert proc.stderr.strip().splitlines() == [expected]
