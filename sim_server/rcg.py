"""rcssserver's game-log format (.rcg, versions 5 and 6 as rcssserver 19 writes them), written from a
freekick game log (sim_server/record.py) so that rcssmonitor, the logplayer and soccerwindow2 can play it.

One record a line, S-expressions, in rcssserver's order::

    ULG6                                        (ULG5)
    (server_param (name value)...)              rcssserver's 202 parameters, by name, our values
    (player_param (name value)...)              the heterogeneous-player generator's 29 parameters
    (player_type (id N)(player_speed_max ...)...) x 18
    (playmode T mode)                           before the show of each cycle whose play mode changed
    (team T left right score_l score_r)         at the first cycle, when the score changes, at the end
    (show T ((b) x y vx vy) ((l 1) TYPE STATE x y vx vy body neck (v h W) [(fp 0 0)]
            (s stamina effort recovery capacity) (c kick dash turn catch move turn_neck change_view
            say tackle pointto attentionto [change_focus])) ...)      all 22 slots, every cycle
    (msg T 1 "(result YYYYMMDDHHMM left_L-vs-right_R)")               when the log closes

What a freekick game log does not carry is written as rcssserver writes its defaults: every player is
of the default type 0 (the 18 player types are all the default type: our server has no heterogeneous
players); the view width is the normal one (visible_angle_normal, the monitor stream does not carry
the width) at high quality; effort and recovery 1 and the capacity stamina_capacity; of the command
counters only kick and catch are counted (from the look's events), the others stay 0; a slot with
nobody in it sits at rcssserver's default position (x = -+3 unum, y = -37) with state 0.
:func:`read_rcg` parses any such file (ours or rcssserver's) into records, for checking.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TextIO

VERSIONS = (5, 6)
#: rcssserver 19's server parameters, in the order it writes them (alphabetical)
SERVER_PARAMS = tuple("""
    audio_cut_dist auto_mode back_dash_rate back_passes ball_accel_max ball_decay ball_rand ball_size
    ball_speed_max ball_stuck_area ball_weight catch_ban_cycle catch_probability catchable_area_l
    catchable_area_w ckick_margin clang_advice_win clang_define_win clang_del_win clang_info_win
    clang_mess_delay clang_mess_per_cycle clang_meta_win clang_rule_win clang_win_size coach
    coach_msg_file coach_port coach_w_referee connect_wait control_radius dash_angle_step
    dash_power_rate dist_noise_rate drop_ball_time effort_dec effort_dec_thr effort_inc effort_inc_thr
    effort_init effort_min extra_half_time extra_stamina fixed_teamname_l fixed_teamname_r
    focus_dist_noise_rate forbid_kick_off_offside foul_cycles foul_detect_probability foul_exponent
    free_kick_faults freeform_send_period freeform_wait_period fullstate_l fullstate_r
    game_log_compression game_log_dated game_log_dir game_log_fixed game_log_fixed_name game_log_version
    game_logging game_over_wait goal_width goalie_max_moves golden_goal half_time hear_decay hear_inc
    hear_max illegal_defense_dist_x illegal_defense_duration illegal_defense_number
    illegal_defense_width inertia_moment keepaway keepaway_length keepaway_log_dated keepaway_log_dir
    keepaway_log_fixed keepaway_log_fixed_name keepaway_logging keepaway_start keepaway_width
    kick_off_wait kick_power_rate kick_rand kick_rand_factor_l kick_rand_factor_r kickable_margin
    land_dist_noise_rate land_focus_dist_noise_rate landmark_file log_date_format log_times
    max_back_tackle_power max_catch_angle max_dash_angle max_dash_power max_goal_kicks max_monitors
    max_tackle_power maxmoment maxneckang maxneckmoment maxpower min_catch_angle min_dash_angle
    min_dash_power minmoment minneckang minneckmoment minpower nr_extra_halfs nr_normal_halfs
    offside_active_area_size offside_kick_margin olcoach_port old_coach_hear pen_allow_mult_kicks
    pen_before_setup_wait pen_coach_moves_players pen_dist_x pen_max_extra_kicks pen_max_goalie_dist_x
    pen_nr_kicks pen_random_winner pen_ready_wait pen_setup_wait pen_taken_wait penalty_shoot_outs
    player_accel_max player_decay player_rand player_size player_speed_max player_speed_max_min
    player_weight point_to_ban point_to_duration port prand_factor_l prand_factor_r profile
    proper_goal_kicks quantize_step quantize_step_l record_messages recover_dec recover_dec_thr
    recover_init recover_min recv_step red_card_probability say_coach_cnt_max say_coach_msg_size
    say_msg_size send_comms send_step send_vi_step sense_body_step side_dash_rate simulator_step
    slow_down_factor slowness_on_top_for_left_team slowness_on_top_for_right_team stamina_capacity
    stamina_inc_max stamina_max start_goal_l start_goal_r stopped_ball_vel synch_micro_sleep synch_mode
    synch_offset synch_see_offset tackle_back_dist tackle_cycles tackle_dist tackle_exponent
    tackle_power_rate tackle_rand_factor tackle_width team_actuator_noise team_l_start team_r_start
    text_log_compression text_log_dated text_log_dir text_log_fixed text_log_fixed_name text_logging
    use_offside verbose visible_angle visible_distance wind_ang wind_dir wind_force wind_none wind_rand
    wind_random
""".split())
#: rcssserver 19's player_param defaults (the heterogeneous-player generator; unused here)
PLAYER_PARAMS = (("allow_mult_default_type", 0), ("catchable_area_l_stretch_max", 1.3),
                 ("catchable_area_l_stretch_min", 1), ("dash_power_rate_delta_max", 0),
                 ("dash_power_rate_delta_min", 0), ("effort_max_delta_factor", -0.004),
                 ("effort_min_delta_factor", -0.004), ("extra_stamina_delta_max", 50), ("extra_stamina_delta_min", 0),
                 ("foul_detect_probability_delta_factor", 0), ("inertia_moment_delta_factor", 25),
                 ("kick_power_rate_delta_max", 0), ("kick_power_rate_delta_min", 0), ("kick_rand_delta_factor", 1),
                 ("kickable_margin_delta_max", 0.1), ("kickable_margin_delta_min", -0.1),
                 ("new_dash_power_rate_delta_max", 0.0008), ("new_dash_power_rate_delta_min", -0.0012),
                 ("new_stamina_inc_max_delta_factor", -6000), ("player_decay_delta_max", 0.1),
                 ("player_decay_delta_min", -0.1), ("player_size_delta_factor", -100),
                 ("player_speed_max_delta_max", 0), ("player_speed_max_delta_min", 0), ("player_types", 18),
                 ("pt_max", 1), ("random_seed", 0), ("stamina_inc_max_delta_factor", 0), ("subs_max", 3))
N_PLAYER_TYPES = 18
#: a player_type's fields after its id, and the server parameter each one is (or a constant)
PLAYER_TYPE_FIELDS = (("player_speed_max", "player_speed_max"), ("stamina_inc_max", "stamina_inc_max"),
                      ("player_decay", "player_decay"), ("inertia_moment", "inertia_moment"),
                      ("dash_power_rate", "dash_power_rate"), ("player_size", "player_size"),
                      ("kickable_margin", "kickable_margin"), ("kick_rand", "kick_rand"),
                      ("extra_stamina", "extra_stamina"), ("effort_max", "effort_max"), ("effort_min", "effort_min"),
                      ("kick_power_rate", "kick_power_rate"), ("foul_detect_probability", "foul_detect_probability"),
                      ("catchable_area_l_stretch", "catchable_area_l_stretch"),
                      ("unum_far_length", "unum_far_length"), ("unum_too_far_length", "unum_too_far_length"),
                      ("team_far_length", "team_far_length"), ("team_too_far_length", "team_too_far_length"),
                      ("player_max_observation_length", "max_observation_length"),
                      ("ball_vel_far_length", "ball_vel_far_length"),
                      ("ball_vel_too_far_length", "ball_vel_too_far_length"),
                      ("ball_max_observation_length", "max_observation_length"), ("flag_chg_far_length", 20),
                      ("flag_chg_too_far_length", 40), ("flag_max_observation_length", "max_observation_length"),
                      ("dist_noise_rate", "dist_noise_rate"), ("focus_dist_noise_rate", "focus_dist_noise_rate"),
                      ("land_dist_noise_rate", "land_dist_noise_rate"),
                      ("land_focus_dist_noise_rate", "land_focus_dist_noise_rate"))
#: rcssserver's player state bits (rcssserver/src/types.h)
STAND, KICK, GOALIE, CATCH = 0x1, 0x2, 0x8, 0x10
#: the command counters of a show entry, in order (v6 adds change_focus)
COUNTERS = ("kick", "dash", "turn", "catch", "move", "turn_neck", "change_view", "say", "tackle", "pointto",
            "attentionto", "change_focus")
TEAM_NAMES = ("FreekickL", "FreekickR")


def num(v: Any) -> str:
    """A number as rcssserver prints it: 0/1 for booleans, else at most 6 significant digits."""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        text = f"{v:.6g}"
        return "0" if text == "-0" else text
    return f'"{v}"'


def _pos(v: Any) -> str:
    """A position or velocity as rcssserver's show has it: rounded to 0.0001, then :func:`num`."""
    return num(round(float(v), 4) + 0.0)


def _params(name: str, pairs: Iterable[tuple[str, Any]]) -> str:
    return f"({name} " + "".join(f"({k} {num(v)})" for k, v in pairs) + ")"


def header_lines(params: dict[str, Any], version: int) -> list[str]:
    """ULG line, server_param, player_param and the player_type lines."""
    fixed = {"game_log_version": version, "game_logging": True, "game_log_compression": 0}
    missing = [k for k in SERVER_PARAMS if k not in params and k not in fixed]
    if missing:
        raise ValueError(f"the game log's server parameters lack {', '.join(missing[:5])}")
    server = [(k, fixed.get(k, params.get(k))) for k in SERVER_PARAMS]
    ptype = [(name, params[src] if isinstance(src, str) else src) for name, src in PLAYER_TYPE_FIELDS]
    return [f"ULG{version}", _params("server_param", server), _params("player_param", PLAYER_PARAMS),
            *(_params("player_type", [("id", i), *ptype]) for i in range(N_PLAYER_TYPES))]


class RcgWriter:
    """Turns freekick look records into .rcg lines, cycle by cycle."""

    def __init__(self, out: TextIO, params: dict[str, Any], version: int = 6, teams: tuple[str, str] = TEAM_NAMES):
        if version not in VERSIONS:
            raise ValueError(f"rcg version must be one of {VERSIONS}, got {version}")
        self.out, self.params, self.version, self.teams = out, params, version, teams
        self.counts: dict[str, list[int]] = {}
        self.mode: str | None = None
        self.score: tuple[int, int] | None = None
        self.cycle = 0
        for line in header_lines(params, version):
            self._line(line)

    def _line(self, text: str) -> None:
        self.out.write(text + "\n")

    def _team(self, cycle: int) -> str:
        left, right = self.teams
        sl, sr = self.score or (0, 0)
        return f"(team {cycle} {left} {right} {sl} {sr})"

    def _entry(self, side: str, unum: int, p: dict | None, flags: int) -> str:
        n = len(COUNTERS) if self.version >= 6 else len(COUNTERS) - 1
        width = num(float(self.params.get("visible_angle_normal", 120.0)) if p is not None else
                    float(self.params.get("visible_angle", 90.0)))
        fp = " (fp 0 0)" if self.version >= 6 else ""
        if p is None:
            x = (-3 if side == "l" else 3) * unum
            cap = num(float(self.params.get("stamina_capacity", 130600.0)))
            return (f"(({side} {unum}) 0 0 {x} -37 0 0 0 0 (v h {width}){fp} "
                    f"(s {num(float(self.params.get('stamina_max', 8000.0)))} 1 1 {cap}) (c {' '.join(['0'] * n)}))")
        counts = self.counts.get(f"{side}{unum}", [0] * len(COUNTERS))
        state = STAND | (GOALIE if p.get("goalie") else 0) | flags
        cap = num(float(self.params.get("stamina_capacity", 130600.0)))
        return (f"(({side} {unum}) 0 0x{state:x} {_pos(p.get('x', 0))} {_pos(p.get('y', 0))} "
                f"{_pos(p.get('vx', 0))} {_pos(p.get('vy', 0))} {num(float(p.get('body', 0)))} "
                f"{num(float(p.get('neck', 0)))} (v h {width}){fp} "
                f"(s {num(round(float(p.get('stamina', 0)), 4))} 1 1 {cap}) "
                f"(c {' '.join(str(c) for c in counts[:n])}))")

    def record(self, look: dict[str, Any]) -> None:
        """Write one cycle: a playmode or team line when they changed, then its show line."""
        cycle = int(look.get("cycle", 0))
        self.cycle = cycle
        mode = str(look.get("mode", ""))
        first = self.mode is None
        if mode != self.mode:
            self._line(f"(playmode {cycle} {mode})")
            self.mode = mode
        sc = look.get("score") or {}
        score = (int(sc.get("l", 0)), int(sc.get("r", 0)))
        if first or score != self.score:
            self.score = score
            self._line(self._team(cycle))
        flags: dict[str, int] = {}
        for e in look.get("events") or []:
            if not isinstance(e, dict) or e.get("type") not in ("kick", "catch") or not e.get("by"):
                continue
            pid = str(e["by"])
            flags[pid] = flags.get(pid, 0) | (KICK if e["type"] == "kick" else CATCH)
            counts = self.counts.setdefault(pid, [0] * len(COUNTERS))
            counts[COUNTERS.index(e["type"])] += 1
        players = {f"{p.get('side')}{p.get('unum')}": p for p in look.get("players") or [] if isinstance(p, dict)}
        b = look.get("ball") or {}
        parts = [f"(show {cycle} (({'b'}) {_pos(b.get('x', 0))} {_pos(b.get('y', 0))} {_pos(b.get('vx', 0))} "
                 f"{_pos(b.get('vy', 0))})"]
        for side in ("l", "r"):
            for unum in range(1, 12):
                pid = f"{side}{unum}"
                parts.append(self._entry(side, unum, players.get(pid), flags.get(pid, 0)))
        self._line(" ".join(parts) + ")")

    def close(self, when: _dt.datetime | None = None) -> None:
        """The result message and the final team line (rcssserver writes both on close)."""
        when = when or _dt.datetime.now()
        left, right = self.teams
        sl, sr = self.score or (0, 0)
        self._line(f'(msg {self.cycle} 1 "(result {when:%Y%m%d%H%M} {left}_{sl}-vs-{right}_{sr})")')
        self._line(self._team(self.cycle))


def export(header: dict[str, Any], records: Iterable[dict[str, Any]], path: str | Path, version: int = 6) -> int:
    """Write a freekick game log (header + look records) as an .rcg file; returns the cycles written.

    Raises ValueError (one line) for a bad version, missing server parameters or an unwritable file.
    """
    params = header.get("server_params") or {}
    try:
        with open(path, "w") as out:
            w = RcgWriter(out, params, version)
            n = 0
            for rec in records:
                if isinstance(rec, dict) and isinstance(rec.get("cycle"), int):
                    w.record(rec)
                    n += 1
            w.close()
    except OSError as exc:
        raise ValueError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    return n


# ---- reading (any .rcg of version 5 or 6: ours or rcssserver's) -----------------------------------
def parse_sexp(text: str) -> list:
    """One S-expression line as nested lists of atoms (strings; a quoted string keeps its quotes)."""
    stack: list[list] = [[]]
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "(":
            stack.append([])
            i += 1
        elif c == ")":
            if len(stack) == 1:
                raise ValueError(f"unbalanced ')' at {i}")
            done = stack.pop()
            stack[-1].append(done)
            i += 1
        elif c == '"':
            j = text.index('"', i + 1)
            stack[-1].append(text[i:j + 1])
            i = j + 1
        elif c.isspace():
            i += 1
        else:
            j = i
            while j < n and not text[j].isspace() and text[j] not in '()"':
                j += 1
            stack[-1].append(text[i:j])
            i = j
    if len(stack) != 1:
        raise ValueError("unbalanced '('")
    return stack[0]


def read_rcg(path: str | Path) -> tuple[int, Iterator[list]]:
    """The version of an .rcg file and an iterator over its records (each the parsed S-expression,
    its first atom the record type).  ValueError when the file does not start with ULG5 or ULG6."""
    f = open(path)
    head = f.readline().strip()
    if head not in (f"ULG{v}" for v in VERSIONS):
        f.close()
        raise ValueError(f"{str(path)!r} is not an rcg v5/v6 game log (header {head[:10]!r})")

    def records() -> Iterator[list]:
        with f:
            for line in f:
                if line.strip():
                    yield parse_sexp(line)[0]

    return int(head[3:]), records()
