"""The env's step rate at both action levels, beside the raw lockstep rate in the same run.

    python benchmarks/env.py [--cycles 2000] [--episodes 200] [--repeat 2]

* ``lockstep``: benchmarks/lockstep.py's trivial-client lockstep (the sim server hosting the router,
  a trainer answering empty cmds, four players answering every sense with a dash, a turn every 10th
  cycle; lowlatency transport as the env uses): cycles/s.
* ``env low x4``: FreeKickEnv controlling all four players at the low level with the same trivial
  policy (only the server and the real trainer run beside it): env steps/s = cycles/s.  The env's
  overhead is ``1 - env / lockstep``: what the env adds (its Python per step: four senses queued and
  turned into observations, four actions validated and sent, the world models, the trainer's
  placement and judge) over the raw lockstep.
* ``env low x2``: the kicker and the receiver controlled, the built-in opponents as processes.
* ``env cells``: one step per episode (the cells played by the learners' skills): episodes/s,
  and the cycles/s of those episodes.

Each measurement runs after a warm-up; ``--repeat`` alternates the lockstep and the env runs (the
machine's load changes during a run).  Beside each rate: the CPU time per cycle of all the processes
of the measurement (the env's own process included), which a loaded machine disturbs less than the
wall-clock rates (the lockstep's is printed by benchmarks/lockstep.py's verbose line).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from benchmarks.lockstep import _cpu_seconds, run_trivial_lockstep  # noqa: E402
from common.runtime import ArgumentParser, run_cli  # noqa: E402

WARMUP = 100


def trivial_actions(env, cycle: int) -> dict:
    """The lockstep benchmark's player: a dash every cycle, a turn every 10th."""
    if cycle % 10 == 0:
        act = {"body": 2, "turn": np.array([30.0], np.float32)}
    else:
        act = {"body": 1, "dash": np.array([100.0, 0.0], np.float32)}
    return {pid: act for pid in env.agents}


def _cpu(env) -> float:
    """CPU seconds so far of the env's process and of its run's processes."""
    return time.process_time() + sum(_cpu_seconds(p.pid) for p in env._res.procs.supervisor.children.values())


def env_low_rate(agents: tuple[str, ...], cycles: int) -> tuple[float, float]:
    """(env steps/s, CPU us per cycle) at the low level with the trivial policy."""
    from services.rl import FreeKickEnv

    env = FreeKickEnv(agents=agents, action_level="low")
    try:
        env.reset(seed=0)
        n, t0, c0 = 0, 0.0, 0.0
        while n < cycles + WARMUP:
            if not env.agents:
                env.reset()
            env.step(trivial_actions(env, n))
            n += 1
            if n == WARMUP:
                t0, c0 = time.perf_counter(), _cpu(env)
        return cycles / (time.perf_counter() - t0), (_cpu(env) - c0) / cycles * 1e6
    finally:
        env.close()


def env_cells_rate(episodes: int) -> tuple[float, float]:
    """(episodes/s, cycles/s) at the cell level."""
    from services.rl import FreeKickEnv

    env = FreeKickEnv()
    rng = np.random.default_rng(0)
    try:
        env.reset(seed=0)
        for _ in range(10):   # warm-up
            env.step({pid: int(rng.integers(35)) for pid in env.agents})
            env.reset()
        c0, t0 = env._cycle, time.perf_counter()
        for _ in range(episodes):
            env.step({pid: int(rng.integers(35)) for pid in env.agents})
            env.reset()
        dt = time.perf_counter() - t0
        return episodes / dt, (env._cycle - c0) / dt
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="benchmarks/env.py", description="The env's step rate beside the raw lockstep.")
    p.add_argument("--cycles", type=int, default=2000)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--repeat", type=int, default=2)

    def run() -> int:
        ns = p.parse_args(argv)
        rows: dict[str, list[float]] = {"lockstep": [], "env low x4": [], "env low x4 cpu us": [], "env low x2": [],
                                        "env low x2 cpu us": [], "env cells ep/s": [], "env cells cycles/s": []}
        for _ in range(ns.repeat):
            rows["lockstep"].append(run_trivial_lockstep("hosted", ns.cycles, lowlatency=True, verbose=True))
            for n, agents in ((4, ("l1", "l2", "r1", "r2")), (2, ("l1", "l2"))):
                rate, cpu = env_low_rate(agents, ns.cycles)
                rows[f"env low x{n}"].append(rate)
                rows[f"env low x{n} cpu us"].append(cpu)
            eps, cps = env_cells_rate(ns.episodes)
            rows["env cells ep/s"].append(eps)
            rows["env cells cycles/s"].append(cps)
            print("  " + "  ".join(f"{k}={v[-1]:.0f}" for k, v in rows.items()), flush=True)
        med = {k: statistics.median(v) for k, v in rows.items()}
        print(f"median of {ns.repeat}: " + ", ".join(f"{k} {v:.1f}" for k, v in med.items()))
        print(f"env overhead at the low level (4 agents, vs the raw lockstep): {1 - med['env low x4'] / med['lockstep']:.1%}")
        return 0

    return run_cli("benchmarks/env.py", run)


if __name__ == "__main__":
    sys.exit(main())
