"""The ``featsel`` command line.

    featsel select FILE [--target COLUMN] (--threshold E | --keep K) [-o OUT.csv] [--report OUT.json]
                   [--bandwidth scott|silverman|H] [--grid-size G] [--removal recount|static|pairwise]
                   [--tie-break last|first|closest] [--per-class [--class-weight uniform|prior]]
                   [--memory-budget SIZE] [--data-dir DIR]
    featsel evaluate ... / featsel sweep ...      (added by featsel.evaluate.register_cli)

FILE is a CSV or ARFF file; a bare data-set name (``sonar``) that is not an
existing path is looked up as ``<data dir>/<name>.csv`` (data dir: ``--data-dir``,
else :func:`featsel.io.default_data_dir`).  The target column is ``--target``,
else a column named ``class`` (any case), else (ARFF) a nominal last attribute,
else none; it is never a feature and is copied to the output after the kept
features.  The selected columns are written with their original strings to
``-o`` (or to standard output), and a JSON report of kept and removed features
with their similarity counters to ``--report``; ``-o`` and ``--report`` are
written together or not at all (complete temporary files in their directories,
then renames; nothing is left behind on error).  A one-line summary goes to
standard error, and a ``featsel: warning: ...`` line when the rows are too few
for the features (:class:`featsel.errors.FeatselWarning`).

Subcommand convention (also for featsel.evaluate): every subparser sets
``func=<callable(args) -> int>`` with ``set_defaults``; the return value is the
exit code.  Bad input: one line ``featsel: error: <problem>`` (``featsel select: error: ...``
for a bad flag of ``select``) on stderr and exit 2, through the one CLI error path of every
command (:mod:`common.runtime`).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

from common.runtime import ArgumentParser, UsageError, run_cli
from featsel.errors import FeatselInputError, FeatselWarning
from featsel.outputs import OutputSet

__all__ = ["main", "build_parser"]


def _keep_value(text: str):
    try:
        if any(ch in text for ch in ".eE"):
            value = float(text)
        else:
            value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--keep must be an int >= 1 or a fraction in (0, 1], got {text!r}") from None
    return value


def _bandwidth_value(text: str):
    if text in ("scott", "silverman"):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--bandwidth must be 'scott', 'silverman' or a positive number, got {text!r}"
        ) from None


def _memory_budget_value(text: str) -> int:
    from featsel.errors import check_memory_budget

    try:
        return check_memory_budget(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a size of at least 1M (e.g. 512M, 1G), got {text!r}") from None


def _resolve_input(file: str, data_dir: str | None) -> Path:
    p = Path(file)
    if p.exists() or p.suffix:
        return p
    from featsel.io import default_data_dir

    directory = Path(data_dir) if data_dir else default_data_dir()
    for suffix in (".csv", ".arff"):
        cand = directory / f"{file}{suffix}"
        if cand.is_file():
            return cand
    return p


def _cmd_select(args) -> int:
    from featsel.errors import check_bandwidth, check_grid_size, check_threshold, resolve_n_keep
    from featsel.io import read_table, write_table

    # parameters first, then the data, and scikit-learn only once both are known to be good
    # (bad input fails fast, with the selector's own messages)
    if args.keep is None:
        check_threshold(args.threshold)
    check_bandwidth(args.bandwidth)
    check_grid_size(args.grid_size)
    path = _resolve_input(args.file, args.data_dir)
    table = read_table(path, target=args.target)
    if args.keep is not None:
        resolve_n_keep(args.keep, table.X.shape[1])
    if np.all(table.X.max(axis=0) == table.X.min(axis=0)):
        raise FeatselInputError(f"{path}: all {table.X.shape[1]} features are constant; nothing to select")
    if args.per_class and table.y is None:
        raise FeatselInputError(f"{path}: --per-class needs a target column (give --target)")
    from featsel.selector import ClassConditionalDistributionSelector, DistributionSelector

    params = dict(bandwidth=args.bandwidth, grid_size=args.grid_size, removal=args.removal,
                  tie_break=args.tie_break, memory_budget=args.memory_budget)
    if args.keep is not None:
        params["n_keep"] = args.keep
    else:
        params["threshold"] = args.threshold
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FeatselWarning)
        if args.per_class:
            selector = ClassConditionalDistributionSelector(class_weight=args.class_weight, **params)
            selector.fit(table.X, table.y)
        else:
            selector = DistributionSelector(**params)
            selector.fit(table.X)
    for w in caught:  # ours as one line each; anything else as Python shows it
        if issubclass(w.category, FeatselWarning):
            print(f"featsel: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    kept = np.flatnonzero(selector.get_support())
    text = write_table(table, kept)
    names = table.feature_names
    partners: dict[int, list[int]] = {k: [] for k in range(len(names))}
    for a, b in selector.similar_pairs_:
        partners[int(a)].append(int(b))
        partners[int(b)].append(int(a))
    report = {
        "input": str(path),
        "target": table.target_name,
        "n_samples": int(table.X.shape[0]),
        "n_features": len(names),
        "method": type(selector).__name__,
        "params": {k: v for k, v in selector.get_params().items()
                   if not (k == "threshold" and args.keep is not None)},
        "threshold_used": selector.threshold_,
        "n_similar_pairs": int(len(selector.similar_pairs_)),
        "n_kept": int(len(kept)),
        "kept": [
            {"index": int(k), "name": names[k], "counter": int(selector.counters_[k])} for k in kept
        ],
        "removed": [
            {
                "order": order + 1,
                "index": int(k),
                "name": names[k],
                "counter": int(selector.counters_[k]),
                "reason": "constant" if selector.constant_[k] else "similar",
                "similar_to": [names[p] for p in sorted(partners[int(k)])],
            }
            for order, k in enumerate(selector.removed_)
        ],
    }
    # -o and --report together or not at all: both complete temporaries first, then the renames
    with OutputSet() as out:
        if args.output is not None:
            out.write_text(args.output, text)
        if args.report is not None:
            out.write_text(args.report, json.dumps(report, indent=2) + "\n")
    if args.output is None:
        sys.stdout.write(text)
    print(
        f"featsel: kept {len(kept)} of {len(names)} features (epsilon {selector.threshold_:.6g}, "
        f"{len(selector.similar_pairs_)} similar pairs, removal {args.removal})",
        file=sys.stderr,
    )
    return 0


def build_parser(with_evaluate: bool = True) -> argparse.ArgumentParser:
    """The ``featsel`` argument parser: ``select`` plus what featsel.evaluate registers.

    ``featsel.evaluate`` is imported here (lazily, not at module import); if it
    is missing or fails to import, ``select`` still works and ``evaluate`` /
    ``sweep`` report that they are unavailable.  ``with_evaluate=False`` skips it
    (``main`` does so for ``featsel select ...`` to start faster).
    """
    parser = ArgumentParser(prog="featsel", description="Distribution-based unsupervised feature selection.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    sel = sub.add_parser("select", help="select features of a CSV/ARFF file",
                         description="Select features by the similarity of their distributions.")
    sel.add_argument("file", metavar="FILE", help="CSV or ARFF file (or a data-set name in --data-dir)")
    sel.add_argument("--target", metavar="COLUMN", default=None,
                     help="target column (default: a column named 'class', for ARFF a nominal last attribute)")
    how = sel.add_mutually_exclusive_group(required=True)
    how.add_argument("--threshold", "-e", type=float, metavar="E", help="epsilon: MSE at or below which two PDFs are similar")
    how.add_argument("--keep", "-k", type=_keep_value, metavar="K", help="keep K features (int) or this fraction (float)")
    sel.add_argument("-o", "--output", metavar="OUT.csv", default=None, help="output CSV (default: stdout)")
    sel.add_argument("--report", metavar="OUT.json", default=None, help="JSON report of kept/removed features")
    sel.add_argument("--bandwidth", type=_bandwidth_value, default="scott", help="scott, silverman or a number")
    sel.add_argument("--grid-size", type=int, default=256, metavar="G")
    sel.add_argument("--removal", choices=("recount", "static", "pairwise"), default="recount")
    sel.add_argument("--tie-break", choices=("last", "first", "closest"), default="last")
    sel.add_argument("--per-class", action="store_true", help="supervised variant: PDFs per class")
    sel.add_argument("--class-weight", choices=("uniform", "prior"), default="uniform")
    sel.add_argument("--memory-budget", type=_memory_budget_value, default="1G", metavar="SIZE",
                     help="working memory of the pair screen, e.g. 512M or 2G (default 1G); never changes the result")
    sel.add_argument("--data-dir", metavar="DIR", default=None, help="where bare data-set names are looked up")
    sel.set_defaults(func=_cmd_select)

    if not with_evaluate:
        return parser
    try:
        from featsel import evaluate  # lazy: written by featsel-eval

        evaluate.register_cli(sub)
    except Exception as err:  # missing or broken: keep `select` working
        reason = f"{type(err).__name__}: {err}"
        for name in ("evaluate", "sweep"):
            if name not in sub.choices:
                missing = sub.add_parser(name, help=f"(unavailable: {reason})", add_help=False)
                missing.set_defaults(func=lambda _args, _n=name, _r=reason: _unavailable(_n, _r),
                                     _accepts_extra=True)
    return parser


def _unavailable(name: str, reason: str) -> int:
    raise UsageError(f"the {name} subcommand is unavailable ({reason})")


def main(argv: list[str] | None = None) -> int:
    """Run the ``featsel`` CLI; returns the exit code (2 with one line on stderr for bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)

    def run() -> int:
        parser = build_parser(with_evaluate=not (argv and argv[0] == "select"))
        args, extra = parser.parse_known_args(argv)
        if extra and not getattr(args, "_accepts_extra", False):
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        try:
            return int(args.func(args) or 0)
        except ValueError as err:   # FeatselInputError, and the input checks of numpy and scikit-learn
            raise UsageError(str(err) or type(err).__name__) from None
        except OSError as err:
            reason = err.strerror or str(err)
            raise UsageError(f"{err.filename}: {reason}" if err.filename else reason) from None

    return run_cli("featsel", run)


if __name__ == "__main__":
    sys.exit(main())
