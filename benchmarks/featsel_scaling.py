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
our selector (two thresholds: few and many similar pairs; median of 15 fits, one BLAS thread),
featsel.rivals.cfs (featsel-eval's re-implementation of Weka's CfsSubsetEval + BestFirst) if
present, and Weka's own CfsSubsetEval + BestFirst -D 1 -N 5 if Weka is installed, three ways:
the whole ``java ... weka.attributeSelection.CfsSubsetEval -i F.arff -s "weka.attributeSelection.
BestFirst -D 1 -N 5"`` process (wall, and CPU of all its threads), the same minus a JVM start
alone (``java -cp weka.jar weka.core.Version``), and ``AttributeSelection.SelectAttributes`` timed
inside the JVM on the already loaded data by a small Java program (first call cold, later calls
JIT-warm; wall and thread CPU).  Every ratio printed is from the same run.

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

from common.runtime import ArgumentParser, UsageError, print_error  # noqa: E402
from featsel.kde import grid_kde, similar_pairs  # noqa: E402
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
    """One scaling measurement (run in a fresh process, one BLAS thread)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _child(n_samples, n_features, eps)


def _child(n_samples: int, n_features: int, eps: float) -> dict:
    DistributionSelector(threshold=eps).fit(beta_data(50, 20, seed=1))  # warm up imports / BLAS
    X = beta_data(n_samples, n_features)
    rss_data = _maxrss_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    sel = DistributionSelector(threshold=eps).fit(X)
    t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0
    rss_fit = _maxrss_mb()
    # stages, with the library functions the selector uses
    t0 = time.perf_counter()
    _, P, _ = grid_kde(X, sel.data_min_, sel.data_range_, "scott", 256)  # no constant columns here
    t_kde = time.perf_counter() - t0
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
        "fit_s": t_fit, "fit_cpu_s": c_fit, "kde_s": t_kde, "pairs_s": t_pairs, "removal_s": t_removal,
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
    print(f"== scaling: {n_samples} instances, Beta features, default parameters (scott, G=256, recount), "
          "1 BLAS thread")
    print(f"{'features':>9} {'eps':>7} {'fit s':>7} {'fit cpu':>8} {'kde s':>7} {'pairs s':>8} {'remove s':>9} "
          f"{'pairs':>9} {'kept':>6} {'traced MB':>10} {'maxRSS MB':>10} {'input MB':>9}")
    rows = []
    for eps in eps_list:
        for n in sizes:
            r = run_child(n_samples, n, eps)
            rows.append(r)
            print(f"{n:>9} {eps:>7g} {r['fit_s']:>7.3f} {r['fit_cpu_s']:>8.3f} {r['kde_s']:>7.3f} {r['pairs_s']:>8.3f} "
                  f"{r['removal_s']:>9.3f} {r['n_pairs']:>9} {r['kept']:>6} {r['tracemalloc_peak_mb']:>10.1f} "
                  f"{r['maxrss_mb']:>10.1f} {r['input_mb']:>9.1f}", flush=True)
    return rows


def _timed(fn, repeats):
    """Median and minimum wall and CPU time (this process, all threads) of ``repeats`` calls."""
    wall, cpu = [], []
    out = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {"wall": float(np.median(wall)), "wall_min": float(min(wall)),
            "cpu": float(np.median(cpu)), "cpu_min": float(min(cpu))}, out


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _run_process(cmd, repeats, timeout=600):
    """Median wall and CPU time (user + system of the child, all its threads) of a command."""
    wall, cpu, proc = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), _children_cpu()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        wall.append(time.perf_counter() - t0)
        cpu.append(_children_cpu() - c0)
        if proc.returncode != 0:
            break
    return {"wall": float(np.median(wall)), "cpu": float(np.median(cpu)), "runs": len(wall)}, proc


# Times Weka's attribute selection inside the JVM (Weka prints no timing of its own): the ARFF
# loading once, then AttributeSelection.SelectAttributes (CfsSubsetEval + BestFirst -D 1 -N 5,
# the same as the command line) several times on the loaded Instances.  The first call is "cold"
# (classes loaded, code interpreted, then JIT-compiled on the way), the later ones "warm".
# Run with the source-file launcher (java File.java, Java 11+): nothing to build.
_WEKA_TIMER = """
import java.lang.management.ManagementFactory;
import java.lang.management.ThreadMXBean;
import weka.attributeSelection.AttributeSelection;
import weka.attributeSelection.BestFirst;
import weka.attributeSelection.CfsSubsetEval;
import weka.core.Instances;
import weka.core.converters.ConverterUtils.DataSource;

public class WekaCfsTimer {
    public static void main(String[] args) throws Exception {
        ThreadMXBean mx = ManagementFactory.getThreadMXBean();
        long w0 = System.nanoTime(), c0 = mx.getCurrentThreadCpuTime();
        Instances data = new DataSource(args[0]).getDataSet();
        data.setClassIndex(data.numAttributes() - 1);
        System.out.println("load " + (System.nanoTime() - w0) / 1e9 + " " + (mx.getCurrentThreadCpuTime() - c0) / 1e9);
        for (int r = 0; r < Integer.parseInt(args[1]); r++) {
            AttributeSelection sel = new AttributeSelection();
            BestFirst search = new BestFirst();
            search.setOptions(new String[] {"-D", "1", "-N", "5"});
            sel.setEvaluator(new CfsSubsetEval());
            sel.setSearch(search);
            long w = System.nanoTime(), c = mx.getCurrentThreadCpuTime();
            sel.SelectAttributes(data);
            System.out.println("select " + (System.nanoTime() - w) / 1e9 + " " + (mx.getCurrentThreadCpuTime() - c) / 1e9
                               + " " + sel.numberAttributesSelected());
        }
    }
}
"""


def _weka_in_jvm(arff: Path, tmp: Path, repeats: int):
    src = tmp / "WekaCfsTimer.java"
    src.write_text(_WEKA_TIMER)
    proc = subprocess.run(["java", "-Xmx1g", "-cp", str(WEKA_JAR), str(src), str(arff), str(repeats)],
                          capture_output=True, text=True, timeout=900)
    rows = [ln.split() for ln in proc.stdout.splitlines() if ln.startswith(("load ", "select "))]
    sel = [(float(r[1]), float(r[2]), int(r[3])) for r in rows if r[0] == "select"]
    if proc.returncode != 0 or not sel:
        return None, (proc.stderr.strip().splitlines() or ["?"])[-1][:200]
    load = next(r for r in rows if r[0] == "load")
    warm = sel[1:] or sel
    return {"load_wall": float(load[1]), "load_cpu": float(load[2]),
            "cold_wall": sel[0][0], "cold_cpu": sel[0][1],
            "warm_wall": float(np.median([w for w, _, _ in warm])), "warm_cpu": float(np.median([c for _, c, _ in warm])),
            "n_warm": len(warm), "n_selected": sel[0][2]}, None


def compare(n_samples, n_features, eps_list, use_cfs=True, use_weka=True, repeats=15, weka_repeats=3):
    print(f"\n== versus CFS: {n_samples} x {n_features} uniform random, random binary class (seed 0)")
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    X = rng.random((n_samples, n_features))
    y = rng.integers(0, 2, n_samples)
    ours = {}
    with threadpool_limits(1):  # single thread: our fit on one core, like Weka's search
        DistributionSelector().fit(X[:50, :20])  # warm up
        DistributionSelector(threshold=eps_list[0]).fit(X)
        for eps in eps_list:
            ours[eps], sel = _timed(lambda e=eps: DistributionSelector(threshold=e).fit(X), repeats)
            o = ours[eps]
            print(f"DistributionSelector eps={eps:g} (1 BLAS thread), {repeats} fits: wall median {o['wall'] * 1e3:.1f} ms "
                  f"(min {o['wall_min'] * 1e3:.1f}), cpu median {o['cpu'] * 1e3:.1f} ms; "
                  f"{len(sel.similar_pairs_)} similar pairs, kept {int(sel.support_.sum())}")
    results = {"ours": ours}

    def ratios(label, wall, cpu):
        parts = [f"eps={eps:g}: wall {wall / o['wall']:.0f}x, cpu {cpu / o['cpu']:.0f}x" for eps, o in ours.items()]
        print(f"  ratio {label} / ours: " + "; ".join(parts))

    if use_cfs:
        try:
            from featsel.rivals.cfs import cfs_select
        except Exception as err:  # not written yet / broken
            print(f"featsel.rivals.cfs: unavailable ({type(err).__name__}: {err})")
        else:
            t, subset = _timed(lambda: cfs_select(X, y), 1)
            results["cfs"] = t
            print(f"featsel.rivals.cfs (Python CFS + BestFirst): wall {t['wall']:.3f} s, cpu {t['cpu']:.3f} s, "
                  f"{len(subset)} selected")
            ratios("Python CFS", t["wall"], t["cpu"])
    if use_weka:
        if not (WEKA_JAR.is_file() and shutil.which("java")):
            print(f"Weka: not installed ({WEKA_JAR} or java missing); apt-get install -y weka")
            return results
        with tempfile.TemporaryDirectory() as tmp:
            arff = Path(tmp) / "random.arff"
            lines = ["@relation random", ""]
            lines += [f"@attribute f{k + 1} numeric" for k in range(n_features)]
            lines += ["@attribute class {a,b}", "", "@data"]
            lines += [",".join(f"{v:.17g}" for v in row) + ("," + "ab"[c]) for row, c in zip(X, y, strict=True)]
            arff.write_text("\n".join(lines) + "\n")
            cli = ["java", "-Xmx1g", "-cp", str(WEKA_JAR), "weka.attributeSelection.CfsSubsetEval",
                   "-i", str(arff), "-s", "weka.attributeSelection.BestFirst -D 1 -N 5"]
            w_cli, proc = _run_process(cli, weka_repeats)
            if proc.returncode != 0:
                print(f"Weka failed: {proc.stderr.strip()[:200]}")
                return results
            w_jvm, _ = _run_process(["java", "-cp", str(WEKA_JAR), "weka.core.Version"], weka_repeats)
            inside, err = _weka_in_jvm(arff, Path(tmp), 1 + weka_repeats)
        sel_line = next((ln for ln in proc.stdout.splitlines() if "Selected attributes" in ln), "?")
        results.update(weka_cli=w_cli, weka_jvm_start=w_jvm, weka_in_jvm=inside)
        print(f"Weka 3.6 CfsSubsetEval + BestFirst -D 1 -N 5 ({sel_line.strip()}):")
        print(f"  whole java process (JVM start, ARFF parsing, search, output), median of {w_cli['runs']}: "
              f"wall {w_cli['wall']:.3f} s, cpu {w_cli['cpu']:.3f} s (all JVM threads: JIT, GC)")
        print(f"  JVM start alone (java -cp weka.jar weka.core.Version), median of {w_jvm['runs']}: "
              f"wall {w_jvm['wall']:.3f} s, cpu {w_jvm['cpu']:.3f} s")
        ratios("whole process", w_cli["wall"], w_cli["cpu"])
        ratios("process - JVM start", w_cli["wall"] - w_jvm["wall"], w_cli["cpu"] - w_jvm["cpu"])
        if inside is None:
            print(f"  in-JVM timing unavailable ({err})")
        else:
            print(f"  inside the JVM: ARFF loading wall {inside['load_wall']:.3f} s; SelectAttributes on the loaded "
                  f"data: first call (cold) wall {inside['cold_wall']:.3f} s, thread cpu {inside['cold_cpu']:.3f} s; "
                  f"later calls (JIT-warm, median of {inside['n_warm']}) wall {inside['warm_wall']:.3f} s, "
                  f"thread cpu {inside['warm_cpu']:.3f} s; {inside['n_selected']} selected")
            ratios("in-JVM search, cold", inside["cold_wall"], inside["cold_cpu"])
            ratios("in-JVM search, warm", inside["warm_wall"], inside["warm_cpu"])
    return results


def main(argv=None) -> int:
    ap = ArgumentParser(prog="benchmarks/featsel_scaling.py", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,5000,10000", help="comma-separated feature counts")
    ap.add_argument("--instances", type=int, default=1000)
    ap.add_argument("--eps", default="0.002,0.01", help="comma-separated thresholds for the scaling part")
    ap.add_argument("--compare-shape", default="500x2000", help="N x n of the CFS comparison")
    ap.add_argument("--compare-eps", default="0.0005,0.002")
    ap.add_argument("--quick", action="store_true", help="small sizes only (a few seconds)")
    ap.add_argument("--no-cfs", action="store_true")
    ap.add_argument("--no-weka", action="store_true")
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--no-wide", action="store_true",
                    help="skip the wide case: 10,000 features of 40 rows (few rows make many PDFs alike)")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    try:
        args = ap.parse_args(argv)
    except UsageError as exc:   # one line, exit 2 (common.runtime's error path)
        print_error(ap.prog, exc)
        return 2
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
    if not args.no_wide:
        print("# wide: 40 rows x 10,000 features (the pair screen's blocks sized to the default 1 GB budget)")
        scaling([10_000], 40, eps_list[:1])
    compare(cN, cn, ceps, use_cfs=not args.no_cfs, use_weka=not args.no_weka)
    return 0


if __name__ == "__main__":
    sys.exit(main())
