"""Would a compiled hot path make a run faster?  The same code compiled with Cython beside the interpreted one,
in process and in a real batched run, alternating.

    python benchmarks/compiled.py [--dir DIR] [--games 20] [--game-cycles 30000] [--pairs 3] [--agent-episodes 200]

Needs Cython (``pip install cython``) and a C compiler; neither is a dependency of freekick.  It copies the
packages to ``--dir`` (default: a temporary directory) and compiles the hot modules there, unchanged
(``cythonize``, no type declarations: the same Python semantics and the same floating-point operations, so the
same games).  The modules that are run with ``python -m`` (the player processes' entry points) cannot be
compiled (a compiled module has no code object to run as ``__main__``) and stay interpreted.  Then it

1. checks that both trees play the same in-process game (the digest of ``services.study.offline_game``);
2. alternates ``benchmarks/agents.py`` (the roles' Python per cycle, in process, hot caches) between the trees;
3. alternates ``benchmarks/games.py --games N`` (one pinned process set of N games, the real processes over
   zenoh) between the trees, and prints game-cycles/s, CPU per game-cycle and each pair's ratio.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from common.runtime import ArgumentParser, UsageError, run_cli  # noqa: E402

#: the modules compiled: the per-cycle code of every process (world model, skills, opponents' decisions, codecs,
#: learners, trainer, server), not the ``python -m`` entry points
MODULES = (
    "common/protocol.py", "common/geometry.py", "common/batch.py",
    "services/players/world_model.py", "services/players/skills.py", "services/players/agent.py",
    "services/players/trilearn.py", "services/players/learning_player.py", "services/players/process.py",
    "services/learning/learner.py", "services/learning/policy.py", "services/learning/heuristics.py",
    "services/learning/cells.py", "services/learning/codec.py", "services/learning/teammate.py",
    "services/trainer/trainer.py", "services/trainer/episode.py",
    "sim_server/physics.py", "sim_server/perception.py", "sim_server/wire.py", "sim_server/simulation.py",
    "sim_server/referee.py", "sim_server/batch.py", "sim_server/server.py",
)
PACKAGES = ("common", "sim_server", "services", "featsel", "benchmarks")
BUILD = """
import sys
from setuptools import setup
from Cython.Build import cythonize
setup(ext_modules=cythonize(sys.argv[1:], quiet=True,
                            compiler_directives={"language_level": 3, "annotation_typing": False, "binding": True}),
      script_args=["build_ext", "--inplace", "--build-temp", "build"])
"""
DIGEST = "from services.study.offline_game import play_game; print(play_game(episodes=40, experiment=1).digest)"


def _run(cmd: list[str], cwd: Path, timeout: float) -> str:
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... in {cwd} failed:\n{p.stderr[-2000:]}")
    return p.stdout


def build(dst: Path) -> float:
    """Copy the packages to ``dst`` and compile MODULES there; the build's wall time in seconds."""
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, dst / pkg, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.c"))
    t0 = time.monotonic()
    _run([sys.executable, "-c", BUILD, *MODULES], dst, 1800)
    missing = [m for m in MODULES if not list((dst / m).parent.glob(Path(m).stem + ".*.so"))]
    if missing:
        raise RuntimeError(f"not compiled: {', '.join(missing)}")
    return time.monotonic() - t0


def agents_total(tree: Path, episodes: int) -> float:
    out = _run([sys.executable, "benchmarks/agents.py", "--episodes", str(episodes), "--repeat", "2"], tree, 600)
    return float(re.search(r"^  total\s+([\d.]+)", out, re.M)[1])


def games_line(tree: Path, games: int, cycles: int) -> tuple[float, str]:
    out = _run([sys.executable, "benchmarks/games.py", "--games", str(games), "--game-cycles", str(cycles),
                "--no-study-check"], tree, 900)
    row = next(line for line in out.splitlines() if re.match(rf"^\s*{games}\s+1\s", line))
    rate = float(row.split()[4])
    per_process = next((line.split(": ", 1)[1] for line in out.splitlines() if line.startswith("CPU us")), "")
    return rate, per_process


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/compiled.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", type=Path, default=None, help="where to build the compiled tree (default: a temporary one)")
    ap.add_argument("--games", type=int, default=20)
    ap.add_argument("--game-cycles", type=int, default=30000)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--agent-episodes", type=int, default=200)
    ns = ap.parse_args(argv)
    if ns.games < 1 or ns.game_cycles < 1 or ns.pairs < 1 or ns.agent_episodes < 1:
        raise UsageError("--games, --game-cycles, --pairs and --agent-episodes must be at least 1")
    if importlib.util.find_spec("Cython") is None:
        raise UsageError("needs Cython: pip install cython")
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(cc) is None:
        raise UsageError(f"needs a C compiler ({cc} not found)")
    tmp = None
    if ns.dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="freekick-compiled-")
        dst = Path(tmp.name)
    else:
        dst = ns.dir.resolve()
        dst.mkdir(parents=True, exist_ok=True)
    try:
        print(f"# {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC: compiling {len(MODULES)} modules in {dst}",
              flush=True)
        print(f"built in {build(dst):.0f} s", flush=True)
        d_plain, d_comp = _run([sys.executable, "-c", DIGEST], REPO, 300), _run([sys.executable, "-c", DIGEST], dst, 300)
        same = d_plain == d_comp
        print(f"in-process game digest: {'the same' if same else 'DIFFERENT'} ({d_plain.strip()[:16]}...)", flush=True)
        if not same:
            return 1
        print("in process (benchmarks/agents.py total, us per cycle, best of 2 games):", flush=True)
        for i in range(ns.pairs):
            a, b = agents_total(REPO, ns.agent_episodes), agents_total(dst, ns.agent_episodes)
            print(f"  pair {i + 1}: interpreted {a:.1f}, compiled {b:.1f}, ratio {b / a:.2f}", flush=True)
        print(f"a run of {ns.games} games (benchmarks/games.py, game-cycles/s; CPU us per game-cycle by process):",
              flush=True)
        for i in range(ns.pairs):
            (a, pa), (b, pb) = games_line(REPO, ns.games, ns.game_cycles), games_line(dst, ns.games, ns.game_cycles)
            print(f"  pair {i + 1}: interpreted {a:.0f} ({pa}); compiled {b:.0f} ({pb}); ratio {b / a:.2f}", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(run_cli("benchmarks/compiled.py", main))
