"""Evaluation harness of the paper: rivals vs the proposed selector, NB and 1-NN, 10-fold CV.

Subcommands (registered on the ``featsel`` CLI by :func:`register_cli`):

``featsel evaluate --data-dir DIR [--datasets sonar ionosphere ecoli] [--protocol weka|sklearn]
[--select-in-fold] [--out OUT]``
    For each data set and method (Baseline, CFS, Consistency, SFS-entropy,
    Proposed): the number of selected features and the weighted NB F1, NB AUC,
    1-NN F1 and 1-NN AUC under stratified 10-fold cross-validation.  Writes
    ``OUT/results.csv``, ``OUT/results.md`` (with the paper's numbers beside
    ours) and ``OUT/fig1.png`` (the paper's Figure 1).

``featsel sweep --dataset NAME [--data-dir DIR] [--thresholds ...] [--out OUT]``
    Kept features and scores of the proposed selector over a range of epsilon
    and every step-4 removal rule: ``OUT/sweep_NAME.csv``, ``.md`` and ``.png``.

Protocols
---------
``weka`` (default): Weka 3.6's ``-x 10 -s 1`` reimplemented (``featsel.weka``):
its folds, NaiveBayes, IBk -K 1; the 1-NN AUC is the weighted AUC of the hard
(one-hot) predictions, which is what the paper's table reports.
``sklearn``: StratifiedKFold(10, shuffle, random_state=1), GaussianNB and
KNeighborsClassifier(1) on features min-max scaled on the training fold.

Selection is done once on the full data (as in the paper) unless
``--select-in-fold``, which repeats it on every training fold.

The Proposed rows use, per data set, the epsilon at which the selector keeps
the paper's number of features (the smallest pairwise PDF MSE value that
leaves that many; see docs/featsel-evaluation.md).  SFS-entropy also keeps the
paper's count.  On a data set the paper does not cover, the Proposed selector
uses its default epsilon and SFS-entropy keeps as many features as it does;
the class order is then the sorted class names.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from featsel.errors import FeatselInputError
from featsel.weka import CLASS_ORDER, cross_validate_weka, weighted_auc, weighted_f1

__all__ = ["METHODS", "PAPER", "register_cli", "evaluate", "sweep", "main", "CSV_COLUMNS"]

METHODS = ["Baseline", "CFS", "Consistency", "SFS-entropy", "Proposed"]
CSV_COLUMNS = ["dataset", "method", "n_selected", "selected", "nb_f1", "nb_auc", "knn_f1", "knn_auc"]

#: The paper's table: (n selected, NB F1, NB AUC, 1-NN F1, 1-NN AUC).
PAPER = {
    "ionosphere": {
        "Baseline": (34, 0.829, 0.935, 0.857, 0.822),
        "CFS": (14, 0.92, 0.958, 0.885, 0.852),
        "Consistency": (7, 0.872, 0.926, 0.875, 0.849),
        "SFS-entropy": (14, 0.778, 0.82, 0.791, 0.747),
        "Proposed": (12, 0.92, 0.958, 0.91, 0.889),
    },
    "ecoli": {
        "Baseline": (7, 0.854, 0.96, 0.801, 0.875),
        "CFS": (6, 0.854, 0.96, 0.799, 0.873),
        "Consistency": (6, 0.854, 0.96, 0.799, 0.873),
        "SFS-entropy": (6, 0.791, 0.947, 0.766, 0.854),
        "Proposed": (6, 0.854, 0.96, 0.799, 0.873),
    },
    "sonar": {
        "Baseline": (60, 0.673, 0.8, 0.865, 0.862),
        "CFS": (19, 0.675, 0.812, 0.836, 0.834),
        "Consistency": (14, 0.666, 0.811, 0.85, 0.847),
        "SFS-entropy": (14, 0.557, 0.658, 0.659, 0.657),
        "Proposed": (14, 0.652, 0.769, 0.88, 0.878),
    },
}

DEFAULT_DATASETS = ["sonar", "ionosphere", "ecoli"]


def _progress(msg: str) -> None:
    print(f"[featsel] {msg}", file=sys.stderr, flush=True)


def class_indices(name: str, y) -> tuple[np.ndarray, list[str]]:
    """Class indices in the ARFF class order of the data set (Weka's UCI order; else sorted)."""
    y = np.asarray(y).astype(str)
    order = CLASS_ORDER.get(name)
    present = sorted(set(y.tolist()))
    if order is None or set(order) != set(present):
        order = present
    idx = {c: k for k, c in enumerate(order)}
    return np.array([idx[v] for v in y], dtype=int), list(order)


def _check_cv_data(name: str, X, y_raw, folds: int = 10) -> None:
    if len(X) < folds:
        raise FeatselInputError(f"{name}: {len(X)} rows, {folds}-fold cross-validation needs at least {folds}")
    if len(set(np.asarray(y_raw).tolist())) < 2:
        raise FeatselInputError(f"{name}: only one class, the evaluation needs at least two")


# --------------------------------------------------------------------------- selection


def proposed_choice(X, n_keep: int, bandwidth="scott") -> dict:
    """The epsilon at which the DistributionSelector keeps ``n_keep`` features.

    The selector's own ``n_keep`` search gives the smallest pairwise-MSE value
    at which the removal rule leaves at most ``n_keep`` features; the selector is
    then refitted with that threshold (pure epsilon mode) and the result says
    whether that leaves exactly ``n_keep``.
    """
    from featsel.selector import DistributionSelector

    probe = DistributionSelector(n_keep=n_keep, bandwidth=bandwidth).fit(X)
    eps = float(probe.threshold_)
    sel = DistributionSelector(threshold=eps, bandwidth=bandwidth).fit(X)
    kept = int(sel.get_support().sum())
    if kept != n_keep:  # epsilon alone cannot hit the count: keep the n_keep cut of the removal sequence
        sel = probe
    how = (f"the smallest pairwise PDF-MSE value at which the selector (removal='recount') keeps the paper's "
           f"{n_keep} features" if kept == n_keep else
           f"no epsilon alone keeps exactly {n_keep} features; the selector's n_keep cut was used")
    return {"epsilon": eps, "exact": kept == n_keep, "how": how,
            "selected": list(np.flatnonzero(sel.get_support()))}


class _Selectors:
    """Per data set: how each method picks columns from (X, y)."""

    def __init__(self, name: str, n_classes: int, X_full, bandwidth="scott") -> None:
        self.name = name
        self.bandwidth = bandwidth
        self.n_classes = n_classes
        paper = PAPER.get(name)
        self.prop_k = paper["Proposed"][0] if paper else None
        if paper:
            self.sfs_k = paper["SFS-entropy"][0]
        else:  # no paper count: SFS keeps as many features as the Proposed selector at its default epsilon
            from featsel.selector import DistributionSelector

            self.sfs_k = int(DistributionSelector(bandwidth=bandwidth).fit(X_full).get_support().sum())
        self.proposed_info: dict | None = None

    def select(self, method: str, X, y, in_fold: bool = False) -> list[int]:
        from featsel.rivals.cfs import cfs_select
        from featsel.rivals.consistency import consistency_select
        from featsel.rivals.sfs_entropy import sfs_entropy_select

        if method == "Baseline":
            return list(range(X.shape[1]))
        if method == "CFS":
            return cfs_select(X, y, self.n_classes)
        if method == "Consistency":
            return consistency_select(X, y, self.n_classes)
        if method == "SFS-entropy":
            return sfs_entropy_select(X, self.sfs_k)
        if method == "Proposed":
            from featsel.selector import DistributionSelector

            if in_fold and self.proposed_info is not None:
                # the epsilon chosen on the full data is the user's parameter; refit it on the fold
                sel = DistributionSelector(threshold=self.proposed_info["epsilon"], bandwidth=self.bandwidth).fit(X)
                return list(np.flatnonzero(sel.get_support()))
            if self.prop_k is not None:
                info = proposed_choice(X, self.prop_k, self.bandwidth)
            else:
                sel = DistributionSelector(bandwidth=self.bandwidth).fit(X)
                info = {"epsilon": float(sel.threshold_), "exact": True,
                        "how": "the selector's default epsilon (no paper count for this data set)",
                        "selected": list(np.flatnonzero(sel.get_support()))}
            if not in_fold:
                self.proposed_info = info
            return info["selected"]
        raise ValueError(f"unknown method {method!r}")


# --------------------------------------------------------------------------- protocols


def _cv_sklearn(X, y, n_classes: int, select=None, seed: int = 1) -> dict:
    import warnings

    from sklearn.model_selection import StratifiedKFold
    from sklearn.naive_bayes import GaussianNB
    from sklearn.neighbors import KNeighborsClassifier

    skf = StratifiedKFold(n_splits=10, shuffle=True, random_state=seed)
    yt, nb_p, kn_pred, n_sel = [], [], [], []
    with warnings.catch_warnings():  # ecoli's 2-row classes: sklearn warns, the split still works
        warnings.simplefilter("ignore", UserWarning)
        splits = list(skf.split(X, y))
    for train, test in splits:
        cols = list(range(X.shape[1])) if select is None else list(select(X[train], y[train]))
        n_sel.append(len(cols))
        Xtr, Xte = X[train][:, cols], X[test][:, cols]
        nb = GaussianNB().fit(Xtr, y[train])
        p = np.zeros((len(test), n_classes))
        p[:, nb.classes_] = nb.predict_proba(Xte)
        lo = Xtr.min(axis=0)
        span = Xtr.max(axis=0) - lo
        span[span == 0] = 1.0
        knn = KNeighborsClassifier(n_neighbors=1).fit((Xtr - lo) / span, y[train])
        kn_pred.append(knn.predict((Xte - lo) / span))
        nb_p.append(p)
        yt.append(y[test])
    yt = np.concatenate(yt)
    p = np.vstack(nb_p)
    kp = np.concatenate(kn_pred)
    return {
        "nb_f1": weighted_f1(yt, np.argmax(p, axis=1), n_classes),
        "nb_auc": weighted_auc(yt, p, n_classes),
        "knn_f1": weighted_f1(yt, kp, n_classes),
        "knn_auc": weighted_auc(yt, np.eye(n_classes)[kp], n_classes),
        "n_selected": n_sel,
    }


def _cv_weka(X, y, n_classes: int, select=None) -> dict:
    cache: dict = {}

    if select is not None:
        counter = {"k": 0}

        def fold_select(Xtr, ytr):
            # NB and 1-NN see the same folds in the same order: select once per fold
            k = counter["k"] % 10
            counter["k"] += 1
            if k not in cache:
                cache[k] = select(Xtr, ytr)
            return cache[k]
    else:
        fold_select = None
    nb = cross_validate_weka(X, y, n_classes, "nb", select=fold_select)
    kn = cross_validate_weka(X, y, n_classes, "1nn", select=fold_select)
    return {
        "nb_f1": nb["f1"],
        "nb_auc": nb["auc"],
        "knn_f1": kn["f1"],
        "knn_auc": kn["auc_hard"],
        "knn_auc_weka": kn["auc"],
        "n_selected": nb["n_selected"],
        "fold_selections": [cache[k] for k in sorted(cache)] if cache else None,
    }


# --------------------------------------------------------------------------- evaluate


def evaluate(data_dir, datasets=None, protocol: str = "weka", select_in_fold: bool = False,
             methods=None, progress=_progress, bandwidth="scott") -> tuple[list[dict], dict]:
    """Run the evaluation; returns (rows, info). Rows carry the CSV fields plus extras."""
    from featsel.io import load_dataset

    datasets = list(dict.fromkeys(datasets or DEFAULT_DATASETS))
    methods = list(methods or METHODS)
    rows: list[dict] = []
    info: dict = {"protocol": protocol, "select_in_fold": select_in_fold, "proposed": {}, "n_features": {},
                  "bandwidth": bandwidth}
    loaded = {name: load_dataset(name, data_dir) for name in datasets}  # bad names fail before any work
    for name, (X, y_raw, _) in loaded.items():
        _check_cv_data(name, X, y_raw)
    for name in datasets:
        X, y_raw, names = loaded[name]
        y, classes = class_indices(name, y_raw)
        k = len(classes)
        info["n_features"][name] = X.shape[1]
        sels = _Selectors(name, k, X, bandwidth)
        for method in methods:
            t0 = time.time()
            full_sel = sels.select(method, X, y)
            if select_in_fold and method != "Baseline":
                def fold_fn(Xtr, ytr, _m=method, _s=sels):
                    return _s.select(_m, Xtr, ytr, in_fold=True)
                Xe, sel_fn = X, fold_fn
            else:
                Xe, sel_fn = X[:, full_sel], None
            res = _cv_weka(Xe, y, k, sel_fn) if protocol == "weka" else _cv_sklearn(Xe, y, k, sel_fn)
            if sel_fn is None:
                n_sel: float = len(full_sel)
                selected = full_sel
            else:
                n_sel = float(np.mean(res["n_selected"]))
                selected = full_sel
            row = {
                "dataset": name,
                "method": method,
                "n_selected": n_sel,
                "selected": " ".join(str(i + 1) for i in selected),
                "nb_f1": res["nb_f1"],
                "nb_auc": res["nb_auc"],
                "knn_f1": res["knn_f1"],
                "knn_auc": res["knn_auc"],
                "knn_auc_weka": res.get("knn_auc_weka"),
                "n_features": X.shape[1],
                "fold_counts": res["n_selected"],
            }
            rows.append(row)
            if method == "Proposed" and sels.proposed_info is not None:
                info["proposed"][name] = dict(sels.proposed_info)
            progress(f"{name} {method}: {n_sel:g} features, NB F1 {row['nb_f1']:.3f} AUC {row['nb_auc']:.3f}, "
                     f"1-NN F1 {row['knn_f1']:.3f} AUC {row['knn_auc']:.3f} ({time.time() - t0:.1f}s)")
    return rows, info


def _fmt_n(v) -> str:
    return f"{v:g}" if isinstance(v, float) and not float(v).is_integer() else str(int(v))


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([r["dataset"], r["method"], _fmt_n(r["n_selected"]), r["selected"],
                        f"{r['nb_f1']:.4f}", f"{r['nb_auc']:.4f}", f"{r['knn_f1']:.4f}", f"{r['knn_auc']:.4f}"])


def results_markdown(rows: list[dict], info: dict) -> str:
    proto = ("Weka 3.6 `-x 10 -s 1` reimplemented (folds, NaiveBayes, IBk -K 1; 1-NN AUC from the hard "
             "predictions, as the paper)" if info["protocol"] == "weka" else
             "scikit-learn: StratifiedKFold(10, shuffle=True, random_state=1), GaussianNB, "
             "KNeighborsClassifier(1) on training-fold min-max scaled features")
    where = ("inside every training fold (`--select-in-fold`; # is the mean over the folds)"
             if info["select_in_fold"] else "once on the full data set (as in the paper)")
    out = ["# featsel evaluation: ours vs the paper", "",
           f"- Protocol: {proto}.", f"- Feature selection: {where}.",
           f"- Proposed: DistributionSelector(bandwidth={info.get('bandwidth', 'scott')!r}, removal='recount', "
           "tie_break='last', grid_size=256), epsilon chosen per data set as below. SFS-entropy: alpha from the "
           "mean distance over all features, the paper's feature count.",
           "- Measures: weighted averages over the classes (Weka's default); each cell is `ours (paper)`; "
           "Δ = ours − paper.", ""]
    for name in dict.fromkeys(r["dataset"] for r in rows):
        paper = PAPER.get(name, {})
        out += [f"## {name}", "",
                "| method | # | NB F1 | NB AUC | 1-NN F1 | 1-NN AUC | max abs Δ |",
                "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in (r for r in rows if r["dataset"] == name):
            p = paper.get(r["method"])
            vals = [r["nb_f1"], r["nb_auc"], r["knn_f1"], r["knn_auc"]]
            if p:
                cells = [f"{_fmt_n(r['n_selected'])} ({p[0]})"] + [f"{v:.3f} ({q:.3f})" for v, q in
                                                                    zip(vals, p[1:], strict=True)]
                gap = max(abs(round(v, 3) - q) for v, q in zip(vals, p[1:], strict=True))
                cells.append(f"{gap:.3f}")
            else:
                cells = [_fmt_n(r["n_selected"])] + [f"{v:.3f}" for v in vals] + ["–"]
            out.append(f"| {r['method']} | " + " | ".join(cells) + " |")
        soft = [r for r in rows if r["dataset"] == name and r.get("knn_auc_weka") is not None]
        if soft:
            out += ["", "1-NN ROC area as Weka prints it (soft IBk scores, not the paper's reading): " +
                    ", ".join(f"{r['method']} {r['knn_auc_weka']:.3f}" for r in soft) + "."]
        prop = info["proposed"].get(name)
        if prop:
            out += ["", f"Proposed: epsilon = {prop['epsilon']:.6g} ({prop['how']}); kept columns "
                    + " ".join(str(i + 1) for i in prop["selected"]) + "."]
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------- sweep


def default_thresholds(X, n: int = 15, bandwidth="scott") -> list[float]:
    """Quantiles (0 .. 100 %) of the pairwise PDF MSE values of the data set."""
    from featsel.kde import pairwise_mse
    from featsel.selector import DistributionSelector

    sel = DistributionSelector(threshold=0.0, bandwidth=bandwidth).fit(X)
    live = ~sel.constant_
    m = pairwise_mse(sel.pdfs_[live])
    iu = np.triu_indices(m.shape[0], k=1)
    vals = m[iu]
    return sorted({float(v) for v in np.quantile(vals, np.linspace(0.0, 1.0, n))})


def sweep(name: str, data_dir, thresholds=None, protocol: str = "weka", progress=_progress,
          bandwidth="scott", tie_breaks=("last",)) -> list[dict]:
    """Fit the proposed selector for every (removal rule, tie-break, epsilon); score each subset."""
    from featsel.io import load_dataset
    from featsel.selector import REMOVAL_RULES, DistributionSelector

    X, y_raw, _ = load_dataset(name, data_dir)
    _check_cv_data(name, X, y_raw)
    y, classes = class_indices(name, y_raw)
    k = len(classes)
    thresholds = list(thresholds) if thresholds else default_thresholds(X, bandwidth=bandwidth)
    rows = []
    for removal in REMOVAL_RULES:
        for tie in tie_breaks:
            for eps in thresholds:
                sel = DistributionSelector(threshold=eps, removal=removal, tie_break=tie, bandwidth=bandwidth).fit(X)
                cols = list(np.flatnonzero(sel.get_support()))
                res = _cv_weka(X[:, cols], y, k) if protocol == "weka" else _cv_sklearn(X[:, cols], y, k)
                rows.append({"dataset": name, "removal": removal, "tie_break": tie, "epsilon": eps,
                             "n_selected": len(cols), "selected": " ".join(str(i + 1) for i in cols),
                             "nb_f1": res["nb_f1"], "nb_auc": res["nb_auc"], "knn_f1": res["knn_f1"],
                             "knn_auc": res["knn_auc"]})
                progress(f"sweep {name} {removal}/{tie} eps={eps:.4g}: {len(cols)} kept")
    return rows


SWEEP_COLUMNS = ["dataset", "removal", "tie_break", "epsilon", "n_selected", "selected", "nb_f1", "nb_auc", "knn_f1",
                 "knn_auc"]


def _write_sweep_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(SWEEP_COLUMNS)
        for r in rows:
            w.writerow([r["dataset"], r["removal"], r["tie_break"], f"{r['epsilon']:.6g}", r["n_selected"],
                        r["selected"],
                        f"{r['nb_f1']:.4f}", f"{r['nb_auc']:.4f}", f"{r['knn_f1']:.4f}", f"{r['knn_auc']:.4f}"])


def write_sweep(rows: list[dict], out: Path, name: str) -> list[Path]:
    """Write ``sweep_<name>.csv``, ``.md`` and ``.png`` into ``out``: all three, or none on error."""
    from featsel.figures import sweep_figure
    from featsel.outputs import OutputSet

    csv_path = out / f"sweep_{name}.csv"
    md = [f"# featsel sweep: {name}", "",
          "Kept features and weighted scores (Weka 3.6 protocol, selection on the full data) per epsilon "
          "and step-4 removal rule.", "",
          "| removal | tie-break | epsilon | # kept | NB F1 | NB AUC | 1-NN F1 | 1-NN AUC |",
          "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        md.append(f"| {r['removal']} | {r['tie_break']} | {r['epsilon']:.4g} | {r['n_selected']} | {r['nb_f1']:.3f} | "
                  f"{r['nb_auc']:.3f} | {r['knn_f1']:.3f} | {r['knn_auc']:.3f} |")
    md_path = out / f"sweep_{name}.md"
    png = out / f"sweep_{name}.png"
    with OutputSet(make_dirs=True) as files:
        files.write_with(csv_path, lambda p: _write_sweep_csv(rows, p))
        files.write_text(md_path, "\n".join(md) + "\n")
        files.write_with(png, lambda p: sweep_figure(rows, p, name))
    return [csv_path, md_path, png]


# --------------------------------------------------------------------------- CLI


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"threshold must be a finite number >= 0, got {text!r}")
    return v


def _bandwidth(text: str):
    if text in ("scott", "silverman"):
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected scott, silverman or a positive number, got {text!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"bandwidth must be a positive finite number, got {text!r}")
    return v


def _out_dir(path: str) -> Path:
    """The output directory, checked but not created (the outputs create it when they are written)."""
    from featsel.outputs import check_output_dir

    return check_output_dir(path, "--out")


def _data_dir(value):
    from featsel.io import default_data_dir

    d = Path(value) if value else default_data_dir()
    if not d.is_dir():
        raise FeatselInputError(f"--data-dir {str(d)!r} is not a directory")
    return d


def _run_evaluate(ns) -> int:
    data_dir = _data_dir(ns.data_dir)
    out = _out_dir(ns.out)
    rows, info = evaluate(data_dir, ns.datasets, ns.protocol, ns.select_in_fold, bandwidth=ns.bandwidth)
    from featsel.figures import figure1
    from featsel.outputs import OutputSet

    with OutputSet(make_dirs=True) as files:  # the three files together, or none of them
        files.write_with(out / "results.csv", lambda p: write_csv(rows, p))
        files.write_text(out / "results.md", results_markdown(rows, info))
        files.write_with(out / "fig1.png", lambda p: figure1(rows, p))
    _progress(f"wrote {out / 'results.csv'}, {out / 'results.md'}, {out / 'fig1.png'}")
    return 0


def _run_sweep(ns) -> int:
    data_dir = _data_dir(ns.data_dir)
    out = _out_dir(ns.out)
    rows = sweep(ns.dataset, data_dir, ns.thresholds, ns.protocol, bandwidth=ns.bandwidth,
                 tie_breaks=list(dict.fromkeys(ns.tie_breaks)))
    paths = write_sweep(rows, out, ns.dataset)
    _progress("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="rivals vs the proposed selector under 10-fold CV (the paper's table)",
                       description="Evaluate Baseline, CFS, Consistency, SFS-entropy and Proposed with NB and 1-NN.")
    p.add_argument("--data-dir", default=None, help="directory with sonar.csv, ionosphere.csv, ecoli.csv "
                   "(default: FEATSEL_DATA_DIR or ../shared/datasets)")
    p.add_argument("--datasets", nargs="+", default=DEFAULT_DATASETS, metavar="NAME")
    p.add_argument("--protocol", choices=["weka", "sklearn"], default="weka")
    p.add_argument("--select-in-fold", action="store_true",
                   help="select inside each training fold (default: once on the full data, as the paper)")
    p.add_argument("--bandwidth", type=_bandwidth, default="scott",
                   help="KDE bandwidth of the Proposed selector: scott, silverman or a number in scaled units")
    p.add_argument("--out", default="featsel-evaluation", help="output directory (default: featsel-evaluation)")
    p.set_defaults(func=_run_evaluate, handler=_run_evaluate)


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="kept features and scores over epsilon and the step-4 removal rules",
                       description="Sweep the proposed selector's epsilon and removal rule on one data set.")
    p.add_argument("--dataset", required=True, metavar="NAME")
    p.add_argument("--data-dir", default=None)
    p.add_argument("--thresholds", nargs="+", type=_positive_float, default=None, metavar="EPS",
                   help="epsilon values (default: 15 quantiles of the pairwise PDF MSE)")
    p.add_argument("--protocol", choices=["weka", "sklearn"], default="weka")
    p.add_argument("--bandwidth", type=_bandwidth, default="scott",
                   help="KDE bandwidth: scott, silverman or a number in scaled units")
    p.add_argument("--tie-breaks", nargs="+", choices=["last", "first", "closest"], default=["last"],
                   help="step-4 tie-break rules to sweep as well (default: last)")
    p.add_argument("--out", default="featsel-evaluation", help="output directory (default: featsel-evaluation)")
    p.set_defaults(func=_run_sweep, handler=_run_sweep)


def register_cli(subparsers) -> None:
    """Add the ``evaluate`` and ``sweep`` subcommands to the featsel CLI's subparsers.

    Each subparser sets ``func`` (and ``handler``) to a callable ``f(namespace) -> int``.
    """
    _add_evaluate(subparsers)
    _add_sweep(subparsers)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m featsel.evaluate evaluate|sweep ...`` is ``featsel evaluate|sweep``."""
    from featsel.cli import main as featsel_main

    return featsel_main(argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
