"""Time and memory of DistributionSelector, and its speed against CFS (ours and Weka's).

    python benchmarks/featsel_scaling.py                 # 1,000 x {1,000, 5,000, 10,000} + comparisons
    python benchmarks/featsel_scaling.py --quick         # 1,000 x {1,000, 2,000}, comparisons on 500 x 500
    python benchmarks/featsel_scaling.py --no-weka --no-cfs --sizes 1000,10000

Part 1 (scaling): 1,000 instances; feature k is Beta(a_k, b_k) with a_k, b_k uniform in
[0.5, 5] (seed 0), so the features have varied shapes and the similarity graph is sparse at small
epsilon.  Each size runs in its own child process so that ru_maxrss is that size's peak.  Printed:
wall time of ``fit`` (default parameters except threshold), the stages (KDE, similar pairs,
removal), the number of similar pairs, and peak memory: tracemalloc peak of the allocations made
by ``fit`` (a second, traced run) and the process's ru_maxrss (which includes the ~8 bytes x N x n
of the input matrix and the interpreter).

Part 2 (versus CFS): 500 x 2,000 uniform random data with a random binary class (seed 0).  Times
our selector (two thresholds: few and many similar pairs), featsel.rivals.cfs (featsel-eval's
re-implementation of Weka's CfsSubsetEval + BestFirst) if present, and Weka's own CfsSubsetEval
(``java -cp /usr/share/java/weka.jar weka.attributeSelection.CfsSubsetEval -i F.arff -s
"weka.attributeSelection.BestFirst -D 1 -N 5"``, wall time of the whole java process, JVM start
included, plus the JVM start alone) if Weka is installed.  Ratios are from the same run.

The machine may be shared: numbers are noisy; run it on an idle machine for real figures.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from featsel.kde import binned_kde, kde_bandwidths, similar_pairs  # noqa: E402
from featsel.selector import DistributionSelector, removal_order  # noqa: E402

WEKA_JAR = Path(os.environ.get("WEKA_JAR", "/usr/share/java/weka.jar"))


def beta_data(n_samples: int, n_features: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.5, 5.0, n_features)
    b = rng.uniform(0.5, 5.0, n_features)
    return rng.beta(a, b, size=(n_samples, n_features))


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def child(n_samples: int, n_features: int, eps: float) -> dict:
    """One scaling measurement (run in a fresh process)."""
    DistributionSelector(threshold=eps).fit(beta_data(50, 20, seed=1))  # warm up imports / BLAS
    X = beta_data(n_samples, n_features)
    rss_data = _maxrss_mb()
    t0 = time.perf_counter()
    sel = DistributionSelector(threshold=eps).fit(X)
    t_fit = time.perf_counter() - t0
    rss_fit = _maxrss_mb()
    # stages, with the library functions the selector uses
    X01 = (X - sel.data_min_) / np.where(sel.constant_, 1.0, sel.data_range_)
    t0 = time.perf_counter()
    _, P = binned_kde(X01, kde_bandwidths(X01, "scott"), 256)
    t_kde = time.perf_counter() - t0
    del X01
    t0 = time.perf_counter()
    i, j, m = similar_pairs(P, eps)
    t_pairs = time.perf_counter() - t0
    t0 = time.perf_counter()
    removal_order(n_features, i, j, m)
    t_removal = time.perf_counter() - t0
    del P, i, j, m
    tracemalloc.start()
    DistributionSelector(threshold=eps).fit(X)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "n_samples": n_samples, "n_features": n_features, "eps": eps,
        "fit_s": t_fit, "kde_s": t_kde, "pairs_s": t_pairs, "removal_s": t_removal,
        "n_pairs": int(len(sel.similar_pairs_)), "kept": int(sel.support_.sum()),
        "tracemalloc_peak_mb": traced_peak / 2**20, "maxrss_mb": rss_fit,
        "maxrss_data_mb": rss_data, "input_mb": X.nbytes / 2**20,
    }


def run_child(n_samples: int, n_features: int, eps: float, timeout: float = 300.0) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", str(n_samples), str(n_features), repr(eps)],
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"child {n_samples}x{n_features} failed: {proc.stderr.strip()[-300:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def scaling(sizes, n_samples, eps_list):
    print(f"== scaling: {n_samples} instances, Beta features, default parameters (scott, G=256, recount)")
    print(f"{'features':>9} {'eps':>7} {'fit s':>7} {'kde s':>7} {'pairs s':>8} {'remove s':>9} "
          f"{'pairs':>9} {'kept':>6} {'traced MB':>10} {'maxRSS MB':>10} {'input MB':>9}")
    rows = []
    for eps in eps_list:
        for n in sizes:
            r = run_child(n_samples, n, eps)
            rows.append(r)
            print(f"{n:>9} {eps:>7g} {r['fit_s']:>7.3f} {r['kde_s']:>7.3f} {r['pairs_s']:>8.3f} "
                  f"{r['removal_s']:>9.3f} {r['n_pairs']:>9} {r['kept']:>6} {r['tracemalloc_peak_mb']:>10.1f} "
                  f"{r['maxrss_mb']:>10.1f} {r['input_mb']:>9.1f}", flush=True)
    return rows


def _best_of(fn, repeats):
    """Best wall time and best CPU time (this process, all threads) of ``repeats`` calls."""
    best = best_cpu = np.inf
    out = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, out


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def compare(n_samples, n_features, eps_list, use_cfs=True, use_weka=True):
    print(f"\n== versus CFS: {n_samples} x {n_features} uniform random, random binary class (seed 0)")
    rng = np.random.default_rng(0)
    X = rng.random((n_samples, n_features))
    y = rng.integers(0, 2, n_samples)
    DistributionSelector().fit(X[:50, :20])  # warm up
    ours, ours_cpu = {}, {}
    for eps in eps_list:
        t, c, sel = _best_of(lambda e=eps: DistributionSelector(threshold=e).fit(X), 5)
        ours[eps], ours_cpu[eps] = t, c
        print(f"DistributionSelector eps={eps:g}: wall {t:.3f} s, cpu {c:.3f} s (best of 5), "
              f"{len(sel.similar_pairs_)} similar pairs, kept {int(sel.support_.sum())}")
    t_ours = min(ours.values())
    t_ours_max = max(ours.values())
    c_ours, c_ours_max = min(ours_cpu.values()), max(ours_cpu.values())
    results = {"ours": ours, "ours_cpu": ours_cpu}
    if use_cfs:
        try:
            from featsel.rivals.cfs import cfs_select
        except Exception as err:  # not written yet / broken
            print(f"featsel.rivals.cfs: unavailable ({type(err).__name__}: {err})")
        else:
            t, c, subset = _best_of(lambda: cfs_select(X, y), 1)
            results["cfs"] = t
            print(f"featsel.rivals.cfs (Python CFS + BestFirst): wall {t:.3f} s, cpu {c:.3f} s, {len(subset)} "
                  f"selected; ratio to ours: wall {t / t_ours_max:.0f}x .. {t / t_ours:.0f}x, "
                  f"cpu {c / c_ours_max:.0f}x .. {c / c_ours:.0f}x")
    if use_weka:
        if not (WEKA_JAR.is_file() and shutil.which("java")):
            print(f"Weka: not installed ({WEKA_JAR} or java missing); apt-get install -y weka")
        else:
            with tempfile.TemporaryDirectory() as tmp:
                arff = Path(tmp) / "random.arff"
                lines = ["@relation random", ""]
                lines += [f"@attribute f{k + 1} numeric" for k in range(n_features)]
                lines += ["@attribute class {a,b}", "", "@data"]
                lines += [",".join(f"{v:.17g}" for v in row) + ("," + "ab"[c]) for row, c in zip(X, y, strict=True)]
                arff.write_text("\n".join(lines) + "\n")
                cmd = ["java", "-Xmx1g", "-cp", str(WEKA_JAR), "weka.attributeSelection.CfsSubsetEval",
                       "-i", str(arff), "-s", "weka.attributeSelection.BestFirst -D 1 -N 5"]
                t0, c0 = time.perf_counter(), _children_cpu()
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                t_weka, c_weka = time.perf_counter() - t0, _children_cpu() - c0
                t0 = time.perf_counter()
                subprocess.run(["java", "-cp", str(WEKA_JAR), "weka.core.Version"], capture_output=True, timeout=60)
                t_jvm = time.perf_counter() - t0
            if proc.returncode != 0:
                print(f"Weka failed: {proc.stderr.strip()[:200]}")
            else:
                sel_line = next((ln for ln in proc.stdout.splitlines() if "Selected attributes" in ln), "?")
                results["weka"] = t_weka
                results["weka_cpu"] = c_weka
                print(f"Weka 3.6 CfsSubsetEval + BestFirst (java process, ARFF parsing and JVM start included): "
                      f"wall {t_weka:.3f} s, cpu {c_weka:.3f} s (JVM start alone: wall {t_jvm:.3f} s); "
                      f"{sel_line.strip()}")
                print(f"ratio Weka / ours: wall {t_weka / t_ours_max:.0f}x (eps={max(ours, key=ours.get):g}) .. "
                      f"{t_weka / t_ours:.0f}x (eps={min(ours, key=ours.get):g}); "
                      f"cpu {c_weka / c_ours_max:.0f}x .. {c_weka / c_ours:.0f}x; "
                      f"wall without JVM start {(t_weka - t_jvm) / t_ours_max:.0f}x .. {(t_weka - t_jvm) / t_ours:.0f}x")
    return results


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"featsel_scaling: {message}\n")


def main(argv=None) -> int:
    ap = _Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,5000,10000", help="comma-separated feature counts")
    ap.add_argument("--instances", type=int, default=1000)
    ap.add_argument("--eps", default="0.002,0.01", help="comma-separated thresholds for the scaling part")
    ap.add_argument("--compare-shape", default="500x2000", help="N x n of the CFS comparison")
    ap.add_argument("--compare-eps", default="0.0005,0.002")
    ap.add_argument("--quick", action="store_true", help="small sizes only (a few seconds)")
    ap.add_argument("--no-cfs", action="store_true")
    ap.add_argument("--no-weka", action="store_true")
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(int(args.child[0]), int(args.child[1]), float(args.child[2]))))
        return 0
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
        eps_list = [float(s) for s in args.eps.split(",")]
        cN, cn = (int(s) for s in args.compare_shape.lower().split("x"))
        ceps = [float(s) for s in args.compare_eps.split(",")]
    except ValueError:
        print("featsel_scaling: bad --sizes/--eps/--compare-shape/--compare-eps", file=sys.stderr)
        return 2
    if args.quick:
        sizes, eps_list, cN, cn = [1000, 2000], eps_list[:1], 500, 500
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S')}  cpus={os.cpu_count()}  load={os.getloadavg()[0]:.2f}")
    if not args.no_scaling:
        scaling(sizes, args.instances, eps_list)
    compare(cN, cn, ceps, use_cfs=not args.no_cfs, use_weka=not args.no_weka)
    return 0


if __name__ == "__main__":
    sys.exit(main())
