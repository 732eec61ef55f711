"""What-if checks of the untrained scoring rates against the Trilearn-like opponents (issue 13): each check
changes one thing that might explain why our untrained goal rates are 2.5-5 times the paper's.

    python benchmarks/opponent_checks.py [--checks default,freeze,goalie-exact,opponents-exact,chase-all,...]
                                         [--experiments 1 3] [--trials 4] [--episodes 150] [--seed 2011]
                                         [--setup-cycles 2] [--details] [--learn [--window 250]]

In-process games (services/study/offline_game.py: the real trainer and agents on the server's Simulation),
the learners frozen at their random initial weights as in ``freekick calibrate`` (with ``--learn`` they learn, as
in a study, and the first and the last ``--window`` episodes of every trial are pooled); trial t of experiment e
plays with seed ``--seed`` + 1000 e + t, the trainer with ``--setup-cycles`` (its default 2; more cycles give the
players longer before the kick).  The checks are not settings of a run:

* ``default``: the default opponents and receiver, unchanged;
* ``freeze``: the receiver first stops a moving ball when its shot needs more acceleration than one kick
  can give (UvA Trilearn's ``kickTo`` stops a moving ball first when the kick needs more than the maximum
  power), and shoots the next cycle: the goalie gets a cycle more to set itself;
* ``goalie-exact``: the goalie's world model is the true state every cycle (no perception noise, no
  unseen ball): is the goalie's information what lets the shots in?
* ``opponents-exact``: the same for the goalie and the defender;
* ``chase-all``: the receiver goes for every pass it sees under way, wherever it was aimed (ours goes only for
  a pass that comes within ``RECEIVE_RADIUS`` of its own cell or near itself);
* ``goalie-sim-intercept``: the goalie's interception point found by simulating its own motion cycle by cycle
  (its current velocity, a turn divided by 1 + inertia_moment x speed, then forward dashes, or backward dashes at
  back_dash_rate for a point behind it), as UvA Trilearn predicts its interceptor's cycles, instead of the
  shared skill's estimate (``skills.reach_cycles``: one turn plus the distance at a planning speed);
* ``setup-positioning``: the goalie and the defender play their rules during the trainer's setup, from the cycle
  after its second placement on (``TrilearnAgent.plays_setup``): the play mode is the opponents' free kick, in
  which the reference's goalie positions on its rectangle; by default every player only looks until "go".

It prints, per check and experiment, the pass and goal rates with their Wilson 95% intervals over the
pooled episodes, and how many received passes the receiver converted; with ``--details`` also the outcome
shares (by the player the episode's end names) and the goalie's distance at the kick from the point of its
rectangle (a hook that reads the server's state: the games are unchanged).
"""

from __future__ import annotations

import collections
import csv
import math
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scipy import stats  # noqa: E402

from common.runtime import ArgumentParser, UsageError, run_cli  # noqa: E402
from services.players import skills  # noqa: E402
from services.players.receiver import Receiver  # noqa: E402
from services.players.trilearn_goalie import rectangle_position  # noqa: E402
from services.study.offline_game import play_game  # noqa: E402
from services.trainer.trainer import COLUMNS  # noqa: E402

CHECKS = ("default", "freeze", "goalie-exact", "opponents-exact", "chase-all", "goalie-sim-intercept",
          "setup-positioning")
EXACT = {"goalie-exact": frozenset({"r1"}), "opponents-exact": frozenset({"r1", "r2"})}


class FreezingReceiver(Receiver):
    """The receiver of the ``freeze`` check: a moving ball that one kick cannot send at full speed
    towards the shot's target is stopped first (a kick that cancels its velocity)."""

    def play(self, cmd) -> None:
        wm = self.wm
        if self.target is not None and wm.kickable() and wm.mode == "play_on":
            vx, vy = skills.shot_velocity(wm, *self.shot_target())
            need = math.hypot(vx - wm.ball.vx, vy - wm.ball.vy)
            if need > skills.kick_rate(wm) * wm.params.maxpower and math.hypot(wm.ball.vx, wm.ball.vy) > 0.1:
                self.look(cmd)
                cmd.body = skills.kick_with_velocity(wm, 0.0, 0.0)
                return
        super().play(cmd)


def simulated_reach(wm, tx: float, ty: float, radius: float, n: int, power: float) -> bool:
    """Whether the player, moving by rcssserver's rules from its believed state, is within ``radius`` of
    (tx, ty) after at most ``n`` cycles: turn first while the target is off the body's line, then dash
    forward, or dash backward (at back_dash_rate) when the target is behind (a ``reachable`` of
    skills.intercept_point)."""
    p = wm.params
    x, y, vx, vy, body = wm.x, wm.y, wm.vx, wm.vy, wm.body
    if math.hypot(tx - x, ty - y) - radius > n * p.player_speed_max:   # out of reach even at top speed
        return False
    accel_max = power * p.dash_power_rate
    for _ in range(n):
        dx, dy = tx - x, ty - y
        d = math.hypot(dx, dy)
        if d <= radius:
            return True
        rel = (math.degrees(math.atan2(dy, dx)) - body + 180.0) % 360.0 - 180.0
        tol = max(8.0, math.degrees(math.atan2(radius, d)))
        if abs(rel) >= 180.0 - tol:   # behind: dash backwards
            a = -accel_max * p.back_dash_rate
        elif abs(rel) > tol:          # turn towards it (a turn at speed turns less)
            speed = math.hypot(vx, vy)
            body += max(-180.0, min(180.0, rel * (1.0 + p.inertia_moment * speed))) / (1.0 + p.inertia_moment * speed)
            a = 0.0
        else:
            a = accel_max
        if a:
            b = math.radians(body)
            vx, vy = vx + a * math.cos(b), vy + a * math.sin(b)
            speed = math.hypot(vx, vy)
            if speed > p.player_speed_max:
                vx, vy = vx * p.player_speed_max / speed, vy * p.player_speed_max / speed
        x, y = x + vx, y + vy
        vx, vy = vx * p.player_decay, vy * p.player_decay
    return math.hypot(tx - x, ty - y) <= radius


def adapter(check: str, experiment: int, seed: int, trial: int, learn: bool):
    """The ``adapt`` hook of play_game for ``check``: the learners frozen unless ``learn``; the receiver
    replaced for ``freeze`` or given an unbounded radius for ``chase-all``; the goalie's interception
    test replaced for ``goalie-sim-intercept``; the opponents playing through the setup for
    ``setup-positioning``."""
    def adapt(agents: dict[str, Any]) -> None:
        if check == "freeze":
            agents["l2"] = FreezingReceiver("l", 2, experiment=experiment, seed=seed, trial=trial)
        if check == "chase-all":
            agents["l2"].receive_radius = math.inf
        if check == "goalie-sim-intercept":
            goalie = agents["r1"]
            goalie.reachable = lambda wm, x, y, radius, n: simulated_reach(wm, x, y, radius, n, goalie.k.dash_power)
        if check == "setup-positioning":
            agents["r1"].plays_setup = agents["r2"].plays_setup = True
        for pid in ("l1", "l2"):
            agents[pid].frozen = not learn
    return adapt


def wilson(k: int, n: int) -> str:
    ci = stats.binomtest(k, n).proportion_ci(method="wilson")
    return f"{k / n:6.1%} [{ci.low:.1%}, {ci.high:.1%}]"


class KickWatch:
    """The ``observe`` hook of play_game: at every free kick (the cycle the mode turns from free_kick_l to
    play_on) the goalie's distance from the point of its rectangle for the ball's place before the kick."""

    def __init__(self) -> None:
        self.distances: list[float] = []
        self._mode = ""

    def __call__(self, sim) -> None:
        look = sim.look()
        if look["mode"] == "play_on" and self._mode == "free_kick_l":
            b, decay = look["ball"], sim.params.ball_decay
            tx, ty = rectangle_position(b["x"] - b["vx"] / decay, b["y"] - b["vy"] / decay)
            g = next(p for p in look["players"] if p["side"] == "r" and p["unum"] == 1)
            self.distances.append(math.hypot(g["x"] - tx, g["y"] - ty))
        self._mode = look["mode"]


def run_check(check: str, experiment: int, trials: int, episodes: int, seed: int, learn: bool,
              windows: dict[str, Callable[[int], bool]], setup_cycles: int = 2,
              watch: KickWatch | None = None) -> dict[str, dict[str, Any]]:
    """Per window (name -> which episode numbers it holds): episodes, passes, goals, received, converted,
    and the episodes per outcome and player (``outcomes``: "OUTCOME/by" -> count)."""
    counts: dict[str, dict[str, Any]] = {}
    for w in windows:
        counts[w] = dict.fromkeys(("episodes", "passes", "goals", "received", "converted"), 0)
        counts[w]["outcomes"] = collections.Counter()
    for t in range(trials):
        s = seed + 1000 * experiment + t
        r = play_game(episodes=episodes, experiment=experiment, seed=s, trial=t,
                      adapt=adapter(check, experiment, s, t, learn),
                      exact=EXACT.get(check, frozenset()), setup_cycles=setup_cycles, observe=watch)
        for line in r.rows:
            row = dict(zip(COLUMNS, next(csv.reader([line])), strict=True))
            goal = row["outcome"] == "GOAL"
            for name, holds in windows.items():
                if not holds(int(row["episode"])):
                    continue
                c = counts[name]
                c["episodes"] += 1
                c["passes"] += row["pass"] == "1"
                c["goals"] += goal
                c["outcomes"][f"{row['outcome']}/{row['by'] or '-'}"] += 1
                if row["pass"] == "1" and row["direct"] != "1":
                    c["received"] += 1
                    c["converted"] += goal
    return counts


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/opponent_checks.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--checks", default=",".join(CHECKS), help=f"comma-separated, of {', '.join(CHECKS)}")
    ap.add_argument("--experiments", type=int, nargs="+", default=[1, 3], choices=(1, 2, 3, 4))
    ap.add_argument("--trials", type=int, default=None, help="trials per check and experiment (4; 10 with --learn)")
    ap.add_argument("--episodes", type=int, default=None, help="episodes per trial (150; 2000 with --learn)")
    ap.add_argument("--seed", type=int, default=2011)
    ap.add_argument("--setup-cycles", type=int, default=2,
                    help="the trainer's cycles from the placement to the go (default 2, as in a run)")
    ap.add_argument("--learn", action="store_true", help="the learners learn; report the first and last --window")
    ap.add_argument("--window", type=int, default=250, help="with --learn: episodes per window (default 250)")
    ap.add_argument("--details", action="store_true",
                    help="also print the outcome shares (% of episodes, by player) and where the goalie stands at "
                         "the kick (its distance from its rectangle point)")
    ns = ap.parse_args(argv)
    trials = ns.trials if ns.trials is not None else (10 if ns.learn else 4)
    episodes = ns.episodes if ns.episodes is not None else (2000 if ns.learn else 150)
    checks = [c.strip() for c in ns.checks.split(",") if c.strip()]
    unknown = [c for c in checks if c not in CHECKS]
    if unknown or not checks:
        raise UsageError(f"--checks must name some of {', '.join(CHECKS)}, got {ns.checks!r}")
    if trials < 1 or episodes < 1 or ns.setup_cycles < 1 or ns.seed < 0:
        raise UsageError("--trials, --episodes and --setup-cycles must be at least 1, and --seed not negative")
    if ns.learn and not 1 <= ns.window <= episodes // 2:
        raise UsageError(f"--window must be between 1 and half the episodes ({episodes // 2}), got {ns.window}")
    if ns.learn:
        windows = {"start": lambda e: e < ns.window, "end": lambda e: e >= episodes - ns.window}
    else:
        windows = {"all": lambda e: True}
    windows_note = f", windows of {ns.window} episodes" if ns.learn else ""
    print(f"# {'learning' if ns.learn else 'frozen'} learners, {trials} trials x {episodes} episodes per check and "
          f"experiment, seed {ns.seed} + 1000 e + t, setup {ns.setup_cycles} cycles{windows_note}", flush=True)
    print(f"{'check':20s} exp {'window':6s} episodes {'passes [95%]':>24s} {'goals [95%]':>24s}  received / converted",
          flush=True)
    for check in checks:
        for e in ns.experiments:
            watch = KickWatch() if ns.details else None
            for name, c in run_check(check, e, trials, episodes, ns.seed, ns.learn, windows,
                                     ns.setup_cycles, watch).items():
                n = c["episodes"]
                conv = f"{c['converted'] / c['received']:.0%}" if c["received"] else "-"
                print(f"{check:20s} {e:3d} {name:6s} {n:8d} {wilson(c['passes'], n):>24s} {wilson(c['goals'], n):>24s}"
                      f"  {c['received']} / {conv}", flush=True)
                if ns.details:
                    shares = ", ".join(f"{k} {v / n:.1%}" for k, v in c["outcomes"].most_common())
                    print(f"  outcomes: {shares}", flush=True)
            if watch is not None and watch.distances:
                d = watch.distances
                q = statistics.quantiles(d, n=4) if len(d) > 1 else [d[0], d[0], d[0]]
                print(f"  goalie at the kick ({len(d)} kicks, every episode): {statistics.median(d):.1f} m from its "
                      f"rectangle point, quartiles {q[0]:.1f}-{q[2]:.1f} m", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli("benchmarks/opponent_checks.py", main))
