"""Batched games: game-cycles/s of ``freekick train --games N`` with the real agents, against N = 1 in
the same run, the memory per game, and the full default study's projected wall time.

    python benchmarks/games.py [--games 1,4,10,16,40] [--game-cycles 12000] [--jobs 1] [--study-jobs 2]
                               [--no-study-check]

Each point is one real run: a server, a trainer and the four real players (trilearn opponents), six OS
processes pinned to one CPU as a study pins its runs (``--cpu``), on their own router on loopback.  Every
game plays about ``--game-cycles / N`` cycles (episodes of about 25 cycles), so each point simulates about
the same number of game-cycles.  The rate is the games' cycles over the trainer's wall time from the
start of play (joins and start-up excluded; summary.json's ``cycles`` and ``wall_s``).  The resident
memory is the six processes' RSS sampled during play (DIR/logs/pids.json), per game and its marginal
cost per added game against N = 1.

The study line runs ``--study-jobs`` process sets at once (one per CPU) at the study's packing
(its default: the 40 trials spread over the jobs, StudyConfig.packing_games) and projects the full default study (4 experiments
x 10 trials x 2000 episodes) from the aggregate rate and the measured cycles per episode, plus the
measured start-up of a run per wave of runs.  The cost model of docs/benchmarks.md:
CPU per game-cycle = (per-message cost) / N + per-game Python.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from common.runtime import ArgumentParser, UsageError, print_error  # noqa: E402
from services.run_config import StudyConfig  # noqa: E402
from services.study.launcher import available_cpus  # noqa: E402

CYCLES_PER_EPISODE = 25   # a first guess, to size the runs; the projection uses the measured value
STUDY_EPISODES = 4 * 10 * 2000


@dataclass
class Point:
    games: int
    jobs: int
    game_cycles: int
    episodes: int
    play_s: float        # the slowest run's wall time from the start of play
    total_s: float       # ... from the launch (start-up and the end included)
    rss_mb: float        # the six processes' peak summed RSS, one run
    cpu_us: float        # CPU of the six processes (and the launcher) per game-cycle during play
    roles_us: dict[str, float]   # ... per process

    @property
    def rate(self) -> float:
        return self.game_cycles / self.play_s if self.play_s > 0 else 0.0


def _rss_mb(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            pass
    return total / 1024.0


_TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])   # utime, stime
        except (OSError, IndexError, ValueError):
            pass
    return total / _TICK


def _rows(out: Path, games: int) -> int:
    n = 0
    for k in range(games):
        try:
            with open(out / f"game-{k}" / "episodes.csv", "rb") as fh:
                n += max(0, fh.read().count(b"\n") - 1)
        except OSError:
            pass
    return n


@dataclass
class Samples:
    """What a run's sampler saw: peak RSS, and (episodes logged, CPU seconds) during play."""

    peak_mb: float = 0.0
    progress: list[tuple[int, float, dict[str, float]]] | None = None


def _sample(out: Path, games: int, launcher: int, done: threading.Event, seen: Samples) -> None:
    seen.progress = []
    while not done.wait(0.5):
        try:
            named = {n: int(p) for n, p in json.loads((out / "logs" / "pids.json").read_text()).items()}
        except (OSError, ValueError):
            continue
        pids = list(named.values())
        seen.peak_mb = max(seen.peak_mb, _rss_mb(pids))
        rows = _rows(out, games)
        if rows:
            roles = {n: _cpu_s([p]) for n, p in named.items()}
            roles["launcher"] = _cpu_s([launcher])
            seen.progress.append((rows, sum(roles.values()), roles))


def _cpu_per_episode(seen: Samples, episodes: int) -> tuple[float, dict[str, float]]:
    """CPU seconds per episode between the first and the last sample of play (the last one before the
    final rows: the end of a run, its summaries and exits, is no play), in all and per process."""
    pts = [p for p in seen.progress or [] if p[0] < episodes] or seen.progress or []
    if len(pts) < 2 or pts[-1][0] == pts[0][0]:
        return float("nan"), {}
    n = pts[-1][0] - pts[0][0]
    roles = {r: (pts[-1][2].get(r, 0.0) - pts[0][2].get(r, 0.0)) / n for r in pts[-1][2]}
    return (pts[-1][1] - pts[0][1]) / n, roles


def run_point(games: int, game_cycles: int, jobs: int, root: Path, seed: int = 2011) -> Point:
    """``jobs`` runs of ``freekick train --games games`` at once, each pinned to its own CPU."""
    cpus = sorted(available_cpus())
    episodes = max(4, math.ceil(game_cycles / games / CYCLES_PER_EPISODE))
    procs, outs, seen, threads, done = [], [], [], [], threading.Event()
    t0 = time.monotonic()
    for j in range(jobs):
        out = root / f"g{games}-j{jobs}-{j}"
        cmd = [sys.executable, "-m", "services.cli", "train", "--experiment", "1", "--episodes", str(episodes),
               "--seed", str(seed + 100 * j), "--out", str(out), "--progress", "0", "--insecure-bus", "--fresh",
               "--cpu", str(cpus[j % len(cpus)]), "--games", str(games)]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        procs.append(subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      text=True))
        outs.append(out)
        seen.append(Samples())
        threads.append(threading.Thread(target=_sample, args=(out, games, procs[-1].pid, done, seen[-1]),
                                        daemon=True))
        threads[-1].start()
    for p in procs:
        _, err = p.communicate(timeout=3600)
        if p.returncode != 0:
            raise RuntimeError(f"freekick train --games {games} failed: {err.strip()[-500:]}")
    total_s = time.monotonic() - t0
    done.set()
    cycles = eps = 0
    play_s = 0.0
    for out in outs:
        for k in range(games):
            s = json.loads((out / f"game-{k}" / "summary.json").read_text())
            cycles += int(s["cycles"])
            eps += int(s["episodes"])
            play_s = max(play_s, float(s["wall_s"]))
    per_episode = cycles / eps if eps else float("nan")
    measured = [_cpu_per_episode(s, episodes * games) for s in seen]
    cpu = [m[0] / per_episode * 1e6 for m in measured]
    roles = {r: v / per_episode * 1e6 for r, v in measured[0][1].items()}
    return Point(games, jobs, cycles, eps, play_s, total_s, max(s.peak_mb for s in seen), sum(cpu) / len(cpu),
                 roles)


def cost_model(points: list[Point]) -> tuple[float, float] | None:
    """``(a, b)`` of CPU per game-cycle = a / N + b, least squares over the points (None with < 2)."""
    pts = [(1.0 / p.games, p.cpu_us) for p in points if math.isfinite(p.cpu_us)]
    if len({x for x, _ in pts}) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    a = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
    return a, my - a * mx


def _parse_list(text: str) -> list[int]:
    try:
        values = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"--games must be comma-separated integers, got {text!r}") from None
    if not values or any(v < 1 for v in values):
        raise UsageError(f"--games needs game counts >= 1, got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/games.py", description=__doc__.splitlines()[0])
    ap.add_argument("--games", default="1,4,10,16,40", help="game counts to measure (default 1,4,10,16,40)")
    ap.add_argument("--game-cycles", type=int, default=12000, help="game-cycles per point (default 12000)")
    ap.add_argument("--jobs", type=int, default=1, help="process sets at once for the sweep (default 1)")
    ap.add_argument("--study-jobs", type=int, default=min(2, len(available_cpus())),
                    help="process sets at once for the study line (default: 2, one per CPU)")
    ap.add_argument("--no-study-check", action="store_true", help="skip the study line")
    try:
        ns = ap.parse_args(argv)
        counts = _parse_list(ns.games)
        if ns.game_cycles < 100 or ns.jobs < 1 or ns.study_jobs < 1:
            raise UsageError("--game-cycles must be >= 100, --jobs and --study-jobs >= 1")
    except UsageError as exc:
        print_error("benchmarks/games.py", exc)
        return 2
    load = os.getloadavg()[0]
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, {len(available_cpus())} CPUs, "
          f"load average {load:.1f} at the start (an idle machine has about 0)")
    print(f"{'N':>4} {'jobs':>4} {'game-cycles':>11} {'play s':>7} {'game-cycles/s':>13} {'vs N=1':>7} "
          f"{'CPU us/game-cycle':>17} {'RSS MB':>7} {'MB/game':>7} {'MB/added game':>13}")
    points: list[Point] = []
    base: Point | None = None
    with tempfile.TemporaryDirectory(prefix="fk-games-") as tmp:
        root = Path(tmp)
        for n in counts:
            p = run_point(n, ns.game_cycles, ns.jobs, root)
            points.append(p)
            base = base or (p if n == 1 else None)
            ratio = f"{p.rate / base.rate:6.2f}x" if base is not None else "      -"
            added = f"{(p.rss_mb - base.rss_mb) / (n - 1):13.1f}" if base is not None and n > 1 else f"{'-':>13}"
            print(f"{n:>4} {p.jobs:>4} {p.game_cycles:>11} {p.play_s:>7.1f} {p.rate:>13.0f} {ratio:>7} "
                  f"{p.cpu_us:>17.0f} {p.rss_mb:>7.0f} {p.rss_mb / n:>7.1f} {added}", flush=True)
        for p in (points[0], points[-1]) if len(points) > 1 else points:
            print(f"CPU us per game-cycle by process at N={p.games}: "
                  + ", ".join(f"{r} {v:.0f}" for r, v in sorted(p.roles_us.items(), key=lambda kv: -kv[1])))
        fit = cost_model(points)
        if fit is not None:
            a, b = fit
            print(f"cost model (least squares over the points): CPU per game-cycle = {a:.0f} us / N + {b:.0f} us; "
                  f"one CPU's limit {1e6 / b:.0f} game-cycles/s as N grows")
        if not ns.no_study_check:
            jobs = ns.study_jobs
            n = StudyConfig(out=root, jobs=jobs, games=None).packing_games(4 * 10)
            p = run_point(n, ns.game_cycles * jobs, jobs, root)
            per_episode = p.game_cycles / p.episodes
            startup = max(0.0, p.total_s - p.play_s)
            waves = math.ceil(4 * 10 / n / jobs)
            projected = STUDY_EPISODES * per_episode / p.rate + waves * startup
            print(f"study packing: {jobs} runs of {n} games at once: {p.rate:.0f} game-cycles/s "
                  f"({per_episode:.1f} cycles per episode, {startup:.0f} s start-up and end per run)")
            print(f"full default study (80,000 episodes, {waves} waves of {jobs} runs): projected {projected:.0f} s "
                  f"= {projected / 60:.1f} min (target: 300 s on an idle 2-core machine; 5,400 game-cycles/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
