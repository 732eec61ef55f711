"""The goalie against real shots: in the real simulation (its noise, the goalie seeing only its own
sense messages), and over the real bus with the real sim server and trainer."""

from __future__ import annotations

import csv
import json
import math
import random

from common.geometry import PITCH
from common.protocol import InitReply, PlayerCmd, Sense, decode, encode
from services.players import skills
from services.players.goalie import PLAN_REACH, Goalie, catchable_now
from services.players.goalie_planning import (
    Aim,
    dash_dir_rate,
    dashing,
    intercept,
    plan,
    reaches,
    run_distance,
)
from services.players.world_model import WorldModel, merged_params
from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from tests.players import goalie_reference as ref
from tests.players.goalie_reference import reach_plan
from tests.players.scripted import ScriptedPlayer, players_on_bus

GOAL_CELL_TARGETS = [(55.0, -4.5), (55.0, 0.0), (55.0, 4.5)]   # the kicker's goal-cell centres


def far_target(ball, goalie):
    """Of the goal-cell centres, the one whose direction from the ball is farthest from the goalie's."""
    g = math.atan2(goalie[1] - ball[1], goalie[0] - ball[0])
    return max(GOAL_CELL_TARGETS, key=lambda t: abs(math.atan2(t[1] - ball[1], t[0] - ball[0]) - g))


def direct_shot(seed: int, strength: float) -> str:
    """A free kick shot as hard as possible from (28.5, y) at a goal cell, the goalie anywhere in the
    goal area facing the ball (the trainer's placement), in the real simulation: "saved" (caught,
    kicked or blocked by the goalie), "goal", or "other"."""
    rng = random.Random(seed)
    params = ServerParams({"half_time": -1})
    sim = Simulation(params, seed=seed)
    sim.join("l", 1, "kicker")
    sim.join("r", 1, "goalie", goalie=True)
    ball = (28.5, rng.uniform(-20.0, 20.0))
    area = PITCH.goal_area
    g = (rng.uniform(area.x_min, area.x_max), rng.uniform(-area.half_width, area.half_width))
    target = rng.choice(GOAL_CELL_TARGETS)
    sim.begin_step()
    sim.trainer_cmds([["move", "ball", ball[0], ball[1], 0.0, 0.0, 0.0], ["move", "l1", ball[0] - 0.5, ball[1], 0.0],
                      ["move", "r1", g[0], g[1], math.degrees(math.atan2(ball[1] - g[1], ball[0] - g[0]))],
                      ["change_mode", "free_kick_l"]])
    sim.end_step()
    goalie = Goalie("r", 1, strength)
    goalie.on_joined(InitReply(True, "r1", 0, params.as_dict()))
    goalie.phase, goalie.episode = "setup", 0
    kicker = WorldModel("l", 1)
    kicker.params = merged_params(params.as_dict())
    kicks = 0
    for t in range(40):
        gcmd = goalie.act(decode(encode(sim.sense("r1")), Sense))
        if t == 1:
            goalie.phase, goalie.t = "play", 0
        kicker.update(decode(encode(sim.sense("l1")), Sense))
        kcmd = PlayerCmd(kicker.cycle)
        if t >= 1 and kicks < 3 and kicker.ball.known() and kicker.kickable():
            kcmd.body, final = skills.plan_kick(kicker, *target, end_speed=None, two_step=kicks == 0)
            kicks = 3 if final else kicks + 1
        sim.begin_step()
        sim.player_cmd("l1", kcmd)
        sim.player_cmd("r1", gcmd)
        sim.end_step()
        b = sim.world.ball
        if b.holder == "r1" or any(e.get("by") == "r1" for e in sim._events):
            return "saved"
        if sim.referee.score["l"] or sim.referee.mode.startswith("goal"):
            return "goal"
        if abs(b.x) > 52.6 or abs(b.y) > 34.1:
            return "other"
    return "other"


def test_the_strongest_goalie_stops_most_direct_free_kicks_and_strength_weakens_it():
    n = 60
    strong = [direct_shot(s, 1.0) for s in range(n)]
    weak = [direct_shot(s, 0.0) for s in range(n)]
    # the goalie starts anywhere in the goal area: a few shots are out of its reach (up to 12 m away
    # from a shot that arrives in 12 cycles); the old goalie (side dashes to its own x line) let
    # in about a quarter
    assert strong.count("saved") >= 0.8 * n, strong.count("saved")
    assert weak.count("goal") >= strong.count("goal") + 0.15 * n, (weak.count("goal"), strong.count("goal"))


def test_dash_rates_and_the_two_reach_plans():
    wm = WorldModel("r", 1)
    side, back = wm.params.side_dash_rate, wm.params.back_dash_rate   # rcssserver 19: 0.4, 0.7
    assert dash_dir_rate(0.0, side, back) == 1.0
    assert abs(dash_dir_rate(90.0, side, back) - 0.4) < 1e-9 and abs(dash_dir_rate(180.0, side, back) - 0.7) < 1e-9
    wm.x, wm.y, wm.body = 50.0, 0.0, 180.0
    # 1 m straight ahead: dash now
    assert reach_plan(wm, 48.5, 0.0, 3, 0.5, 100.0)[0] == "dash"
    # 6 m to the side in 8 cycles: a side dash (0.4) cannot, turning first can
    assert reach_plan(wm, 50.0, 6.0, 8, 1.0, 100.0)[0] == "turn"
    # ... unless the turn would put the ball out of sight
    assert reach_plan(wm, 50.0, 6.0, 8, 1.0, 100.0, keep=(50.0, -20.0)) is False
    # already there: no command
    assert reach_plan(wm, 50.5, 0.0, 2, 1.0, 100.0) is None


def test_catch_rectangle_test_and_no_body_turn_in_setup():
    wm = WorldModel("r", 1)
    wm.x, wm.y, wm.body = 50.0, 0.0, 180.0
    wm.ball.x, wm.ball.y, wm.ball.seen = 49.0, 0.2, 0
    ok, direction = catchable_now(wm, 1.0)
    assert ok and abs(direction) < 20.0
    wm.ball.x, wm.ball.y = 50.0, 1.0   # at 90 degrees, 1 m: inside the turned rectangle
    assert catchable_now(wm, 1.0)[0]
    wm.ball.x, wm.ball.y = 50.8, 0.0   # behind the body
    assert not catchable_now(wm, 1.0)[0]
    g = Goalie("r", 1)
    for k in range(4):
        cmd = PlayerCmd(k)
        g.setup_scan(cmd, k)
        assert cmd.body is None


SHOTS = [  # (ball y, goalie x, goalie y): the goalie anywhere in its goal area, as the trainer places it
    (-7.0, 47.8, 2.8), (-17.1, 49.9, -2.5), (-17.7, 49.8, -8.5), (-2.7, 47.4, -7.5), (-3.0, 51.5, -6.9),
    (-11.1, 50.5, 8.2), (3.1, 49.2, 8.7), (-18.1, 51.7, -3.9), (-14.2, 47.6, -3.5), (12.6, 48.0, 1.5),
    (5.6, 49.0, 0.9), (-17.5, 47.3, -5.4), (7.2, 49.4, -3.4), (3.4, 49.5, -3.7), (11.8, 50.8, -4.7),
    (3.0, 49.9, 6.9),
]


class ShotScript(ScriptedPlayer):
    """l1 shoots once, as hard as possible, at the goal cell farthest from the goalie; l2 and r2
    stand still far away."""

    def act(self, sense) -> PlayerCmd:
        self.follow_trainer(sense)
        cmd = PlayerCmd(sense.cycle)
        if self.pid == "l1" and self.go and not self.kicked and sense.ball is not None and sense.ball.dist <= 1.0:
            by, gx, gy = SHOTS[self.episode % len(SHOTS)]
            tx, ty = far_target((28.5, by), (gx, gy))
            cmd.body = ["kick", 100.0, round(math.degrees(math.atan2(ty - by, tx - 28.5)), 1)]
            self.kicked = True
        return cmd


def test_direct_free_kicks_over_the_bus_are_mostly_saved(router, spawn, tmp_path):
    run = "tgoalie"
    placements = tmp_path / "placements.json"
    placements.write_text(json.dumps([
        {"ball": [28.5, by], "l1": [28.0, by, 0.0], "l2": [33.0, -30.0 if by > 0 else 30.0], "r1": [gx, gy],
         "r2": [38.0, 30.0 if by > 0 else -30.0]} for by, gx, gy in SHOTS]))
    out = tmp_path / "shots"
    spawn("-m", "sim_server", "--run", run, "--connect", router, "--synch", "--seed", "3", "--param", "half_time=-1")
    trainer = spawn("-m", "services.trainer", "--run", run, "--connect", router, "--episodes", str(len(SHOTS)),
                    "--out", str(out), "--placements", str(placements), "--progress", "0", "--join-wait", "30")
    goalie = Goalie("r", 1, strength=1.0)
    agents = {"l1": ShotScript("l1"), "l2": ShotScript("l2"), "r1": goalie, "r2": ShotScript("r2")}
    with players_on_bus(router, run, agents):
        rc = trainer.wait(timeout=90)
        assert rc == 0, trainer.stderr.read()
        with open(out / "episodes.csv", newline="") as fh:
            got = list(csv.DictReader(fh))
        saved = [r for r in got if r["outcome"] == "CAPTURED_BY_DEFENSE" and r["by"] == "r1"]
        assert len(got) == len(SHOTS)
        # three of these start 7-9 m off the shot's line, out of reach (the in-simulation test above
        # is the finer measure); at least three quarters must be caught or blocked
        assert len(saved) >= 12, [(r["outcome"], r["by"], r["cycles"]) for r in got]


def test_fast_planners_agree_with_their_reference_implementations():
    """plan/reaches/intercept/go_to/track (the goalie's hot path, services/players/goalie_planning.py)
    give exactly what reach_plan/run_distance and the plain loops of tests/players/goalie_reference.py
    give, over random states: a shortcut that changed a decision would show here before it showed
    in a game."""
    rnd = random.Random(5)
    g = Goalie("r", 1, 1.0)
    wm = g.wm
    area = wm.pitch.penalty_area
    dz = None
    checked = 0
    for _ in range(4000):
        wm.x, wm.y = rnd.uniform(40.0, 52.0), rnd.uniform(-12.0, 12.0)
        wm.body = rnd.uniform(-180.0, 180.0)
        wm.vx, wm.vy = rnd.uniform(-0.6, 0.6), rnd.uniform(-0.6, 0.6)
        wm.ball.x, wm.ball.y = rnd.uniform(20.0, 52.0), rnd.uniform(-20.0, 20.0)
        wm.ball.vx, wm.ball.vy, wm.ball.seen = rnd.uniform(-3.0, 3.0), rnd.uniform(-2.0, 2.0), 0
        tx, ty = rnd.uniform(40.0, 52.5), rnd.uniform(-10.0, 10.0)
        n, radius, power = rnd.randint(1, 40), rnd.uniform(0.3, 1.5), rnd.choice((60.0, 85.0, 100.0))
        dz = dashing(wm, power, dz)
        dx, dy = tx - wm.x, ty - wm.y
        d = math.hypot(dx, dy)
        fast = plan(dz, wm, math.hypot(wm.vx, wm.vy), Aim(dz, wm, tx, ty, dx, dy, d), n, radius, d - radius)
        assert fast == reach_plan(wm, tx, ty, n, radius, power, keep=(wm.ball.x, wm.ball.y))
        for dashes in (0, 1, 5, 17, 40):
            accel, v0, gap = rnd.uniform(0.0, 0.7), rnd.uniform(-0.5, 1.0), rnd.uniform(-1.0, 25.0)
            assert reaches(dashes, accel, v0, 0.4, 1.05, gap, dz.coast) == (run_distance(dashes, accel, v0, 0.4, 1.05) >= gap)
        assert g.track() == (ref.path(g), g.is_shot())
        assert g.track(want_shot=False)[0] == ref.path(g)
        path = ref.path(g)
        a, b = intercept(dz, wm, path, radius, area, g.sign), ref.intercept(wm, path, radius, power, area, g.sign)
        assert (a is None and b is None) or (a.n, a.x, a.y, a.cmd) == (b.n, b.x, b.y, b.cmd)
        g.p.power = power
        tolerance = rnd.choice((0.2, 0.5, radius))
        assert g.go_to(tx, ty, tolerance) == ref.approach(wm, tx, ty, tolerance, power)
        checked += 1
    assert checked == 4000


def test_the_goalie_plans_to_its_catch_reach_inside_its_penalty_area():
    g = Goalie("r", 1, 1.0)
    wm = g.wm
    wm.x, wm.y, wm.body = 50.0, 0.0, 180.0
    wm.ball.x, wm.ball.y, wm.ball.vx, wm.ball.vy, wm.ball.seen = 40.0, 0.0, 1.0, 0.0, 0
    path, shot = g.track()
    got = g.intercept_plan(path)
    radius = wm.params.catchable_area_l * g.p.reach * PLAN_REACH
    want = ref.intercept(wm, path, radius, g.p.power, wm.pitch.penalty_area, g.sign)
    assert shot and got is not None and (got.n, got.x, got.y, got.cmd) == (want.n, want.x, want.y, want.cmd)
    g.wm.ball.x = 30.0   # the path's first points lie outside the penalty area (x < 36): not planned for
    path, _ = g.track()
    got = g.intercept_plan(path)
    assert got is not None and got.x >= wm.pitch.penalty_area.x_min


def test_the_goalie_keeps_the_goal_of_the_pitch_its_init_reply_describes():
    g = Goalie("r", 1)
    assert g.goal_x == 52.5
    g.on_joined(InitReply(True, "r1", 0, {"pitch_length": 100.0, "penalty_area_length": 15.0}))
    assert g.goal_x == 50.0 and g.wm.pitch.penalty_area.x_min == 35.0
    assert Goalie("l", 1).goal_x == -52.5
