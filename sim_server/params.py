"""The one table of server parameters, with rcssserver 19's names and defaults.

``RCSSSERVER_DEFAULTS`` is the ``server::`` list that the rcssserver 19.0.0 binary writes on its
first start (shared/rcssserver-19-defaults.txt), value for value.  ``FREEKICK_DEFAULTS`` adds the
numbers rcssserver keeps as compile-time constants or per-player-type observation values (pitch and
area sizes, identity-fading lengths) and freekick's own few (synch timeout, fullstate, self-localisation
noise).  ``FREEKICK_CHANGED`` lists the rcssserver defaults freekick runs with a different value (each
with its reason).  Every value can be overridden by ``--config FILE`` (JSON or TOML) and then
``--param name=value``; the whole table goes out in the init reply.

Units as rcssserver: metres, degrees, cycles unless the name says ms or s (``half_time`` is seconds).
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: rcssserver 19.0.0 ``server::`` defaults, unchanged (names and values of the binary's dump).
RCSSSERVER_DEFAULTS: dict[str, Any] = {
    "version": "19.0.0",
    "catch_ban_cycle": 5,
    "clang_advice_win": 1,
    "clang_define_win": 1,
    "clang_del_win": 1,
    "clang_info_win": 1,
    "clang_mess_delay": 50,
    "clang_mess_per_cycle": 1,
    "clang_meta_win": 1,
    "clang_rule_win": 1,
    "clang_win_size": 300,
    "coach_port": 6001,
    "connect_wait": 300,
    "drop_ball_time": 100,
    "extra_half_time": 100,
    "foul_cycles": 5,
    "freeform_send_period": 20,
    "freeform_wait_period": 600,
    "game_log_compression": 0,
    "game_log_version": 6,
    "game_over_wait": 100,
    "goalie_max_moves": 2,
    "half_time": 300,
    "hear_decay": 1,
    "hear_inc": 1,
    "hear_max": 1,
    "illegal_defense_duration": 20,
    "illegal_defense_number": 0,
    "keepaway_start": -1,
    "kick_off_wait": 100,
    "max_goal_kicks": 3,
    "max_monitors": -1,
    "nr_extra_halfs": 2,
    "nr_normal_halfs": 2,
    "olcoach_port": 6002,
    "pen_before_setup_wait": 10,
    "pen_max_extra_kicks": 5,
    "pen_nr_kicks": 5,
    "pen_ready_wait": 10,
    "pen_setup_wait": 70,
    "pen_taken_wait": 150,
    "point_to_ban": 5,
    "point_to_duration": 20,
    "port": 6000,
    "recv_step": 10,
    "say_coach_cnt_max": 128,
    "say_coach_msg_size": 128,
    "say_msg_size": 10,
    "send_step": 150,
    "send_vi_step": 100,
    "sense_body_step": 100,
    "simulator_step": 100,
    "slow_down_factor": 1,
    "start_goal_l": 0,
    "start_goal_r": 0,
    "synch_micro_sleep": 1,
    "synch_offset": 60,
    "synch_see_offset": 0,
    "tackle_cycles": 10,
    "text_log_compression": 0,
    "auto_mode": False,
    "back_passes": True,
    "coach": False,
    "coach_w_referee": False,
    "forbid_kick_off_offside": True,
    "free_kick_faults": True,
    "fullstate_l": False,
    "fullstate_r": False,
    "game_log_dated": True,
    "game_log_fixed": False,
    "game_logging": True,
    "golden_goal": False,
    "keepaway": False,
    "keepaway_log_dated": True,
    "keepaway_log_fixed": False,
    "keepaway_logging": True,
    "log_times": False,
    "old_coach_hear": False,
    "pen_allow_mult_kicks": True,
    "pen_coach_moves_players": True,
    "pen_random_winner": False,
    "penalty_shoot_outs": True,
    "profile": False,
    "proper_goal_kicks": False,
    "record_messages": False,
    "send_comms": False,
    "synch_mode": False,
    "team_actuator_noise": False,
    "text_log_dated": True,
    "text_log_fixed": False,
    "text_logging": True,
    "use_offside": True,
    "verbose": False,
    "wind_none": False,
    "wind_random": False,
    "audio_cut_dist": 50.0,
    "back_dash_rate": 0.7,
    "ball_accel_max": 2.7,
    "ball_decay": 0.94,
    "ball_rand": 0.05,
    "ball_size": 0.085,
    "ball_speed_max": 3.0,
    "ball_stuck_area": 3.0,
    "ball_weight": 0.2,
    "catch_probability": 1.0,
    "catchable_area_l": 1.2,
    "catchable_area_w": 1.0,
    "ckick_margin": 1.0,
    "control_radius": 2.0,
    "dash_angle_step": 1.0,
    "dash_power_rate": 0.006,
    "dist_noise_rate": 0.0125,
    "effort_dec": 0.005,
    "effort_dec_thr": 0.3,
    "effort_inc": 0.01,
    "effort_inc_thr": 0.6,
    "effort_init": 1.0,
    "effort_min": 0.6,
    "extra_stamina": 50.0,
    "focus_dist_noise_rate": 0.0125,
    "foul_detect_probability": 0.5,
    "foul_exponent": 10.0,
    "goal_width": 14.02,
    "illegal_defense_dist_x": 16.5,
    "illegal_defense_width": 40.32,
    "inertia_moment": 5.0,
    "keepaway_length": 20.0,
    "keepaway_width": 20.0,
    "kick_power_rate": 0.027,
    "kick_rand": 0.1,
    "kick_rand_factor_l": 1.0,
    "kick_rand_factor_r": 1.0,
    "kickable_margin": 0.7,
    "land_dist_noise_rate": 0.00125,
    "land_focus_dist_noise_rate": 0.00125,
    "max_back_tackle_power": 0.0,
    "max_catch_angle": 90.0,
    "max_dash_angle": 180.0,
    "max_dash_power": 100.0,
    "max_tackle_power": 100.0,
    "maxmoment": 180.0,
    "maxneckang": 90.0,
    "maxneckmoment": 180.0,
    "maxpower": 100.0,
    "min_catch_angle": -90.0,
    "min_dash_angle": -180.0,
    "min_dash_power": 0.0,
    "minmoment": -180.0,
    "minneckang": -90.0,
    "minneckmoment": -180.0,
    "minpower": -100.0,
    "offside_active_area_size": 2.5,
    "offside_kick_margin": 9.15,
    "pen_dist_x": 42.5,
    "pen_max_goalie_dist_x": 14.0,
    "player_accel_max": 1.0,
    "player_decay": 0.4,
    "player_rand": 0.1,
    "player_size": 0.3,
    "player_speed_max": 1.05,
    "player_speed_max_min": 0.75,
    "player_weight": 60.0,
    "prand_factor_l": 1.0,
    "prand_factor_r": 1.0,
    "quantize_step": 0.1,
    "quantize_step_l": 0.01,
    "recover_dec": 0.002,
    "recover_dec_thr": 0.3,
    "recover_init": 1.0,
    "recover_min": 0.5,
    "red_card_probability": 0.0,
    "side_dash_rate": 0.4,
    "slowness_on_top_for_left_team": 1.0,
    "slowness_on_top_for_right_team": 1.0,
    "stamina_capacity": 130600.0,
    "stamina_inc_max": 45.0,
    "stamina_max": 8000.0,
    "stopped_ball_vel": 0.01,
    "tackle_back_dist": 0.0,
    "tackle_dist": 2.0,
    "tackle_exponent": 6.0,
    "tackle_power_rate": 0.027,
    "tackle_rand_factor": 2.0,
    "tackle_width": 1.25,
    "visible_angle": 90.0,
    "visible_distance": 3.0,
    "wind_ang": 0.0,
    "wind_dir": 0.0,
    "wind_force": 0.0,
    "wind_rand": 0.0,
    "coach_msg_file": "",
    "fixed_teamname_l": "",
    "fixed_teamname_r": "",
    "game_log_dir": "./",
    "game_log_fixed_name": "rcssserver",
    "keepaway_log_dir": "./",
    "keepaway_log_fixed_name": "rcssserver",
    "landmark_file": "~/.rcssserver-landmark.xml",
    "log_date_format": "%Y%m%d%H%M%S-",
    "team_l_start": "",
    "team_r_start": "",
    "text_log_dir": "./",
    "text_log_fixed_name": "rcssserver",
}

_PITCH_DIAGONAL = math.hypot(105.0, 68.0)

#: Values rcssserver does not list under ``server::`` (compile-time constants, the default player
#: type's observation lengths) and freekick's own parameters.
FREEKICK_DEFAULTS: dict[str, Any] = {
    # field geometry (rcssserver compile-time constants)
    "pitch_length": 105.0,
    "pitch_width": 68.0,
    "pitch_margin": 5.0,
    "goal_depth": 2.44,
    "goal_post_radius": 0.06,
    "penalty_area_length": 16.5,
    "penalty_area_width": 40.32,
    "goal_area_length": 5.5,
    "goal_area_width": 18.32,
    "center_circle_r": 9.15,
    # default player type (heterogeneous types are not modelled)
    "effort_max": 1.0,
    "catchable_area_l_stretch": 1.0,
    # observation lengths of the default player type, protocol >= 18
    "unum_far_length": 20.0,
    "unum_too_far_length": 40.0,
    "team_far_length": _PITCH_DIAGONAL,
    "team_too_far_length": _PITCH_DIAGONAL,
    "ball_vel_far_length": 20.0,
    "ball_vel_too_far_length": 40.0,
    "max_observation_length": _PITCH_DIAGONAL,
    # synch-see view cones (full width, degrees) and intervals (cycles) of protocol >= 18
    "visible_angle_narrow": 60.0,
    "visible_angle_normal": 120.0,
    "visible_angle_wide": 180.0,
    "see_interval_narrow": 1,
    "see_interval_normal": 2,
    "see_interval_wide": 3,
    # referee waits in stoppage modes before the restart (rcssserver's AFTER_*_WAIT constants)
    "after_goal_wait": 50,
    "after_offside_wait": 30,
    "after_fault_wait": 30,
    # freekick
    "synch_timeout_ms": 1000,
    "fullstate": False,
    "self_pos_noise": 0.1,
    "self_dir_noise": 1.0,
    "deterministic": False,
    "seed": -1,
}

#: rcssserver defaults freekick changes, and why.
FREEKICK_CHANGED: dict[str, tuple[Any, str]] = {
    "synch_mode": (True, "lockstep is the default for training; --realtime turns it off"),
}

#: Parameters zeroed by ``--deterministic`` (every random perturbation of the physics and of the
#: player's own localisation; HFO's flag does the same for the physics).
NOISE_PARAMS: tuple[str, ...] = (
    "kick_rand", "ball_rand", "player_rand", "wind_rand", "self_pos_noise", "self_dir_noise",
)

DEFAULTS: dict[str, Any] = {**RCSSSERVER_DEFAULTS, **FREEKICK_DEFAULTS,
                            **{k: v for k, (v, _why) in FREEKICK_CHANGED.items()}}
assert not set(RCSSSERVER_DEFAULTS) & set(FREEKICK_DEFAULTS)

_TRUE = {"true", "1", "on", "yes"}
_FALSE = {"false", "0", "off", "no"}


def coerce(name: str, value: Any) -> Any:
    """Return ``value`` converted to the type of parameter ``name``; ValueError names the problem."""
    if name not in DEFAULTS:
        raise ValueError(f"unknown server parameter {name!r}")
    default = DEFAULTS[name]
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise ValueError(f"server parameter {name} must be true or false, got {value!r}")
    if isinstance(default, int):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                pass
        raise ValueError(f"server parameter {name} must be an integer, got {value!r}")
    if isinstance(default, float):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            number = float(value)
        elif isinstance(value, str):
            try:
                number = float(value.strip())
            except ValueError:
                raise ValueError(f"server parameter {name} must be a number, got {value!r}") from None
        else:
            raise ValueError(f"server parameter {name} must be a number, got {value!r}")
        if not math.isfinite(number):
            raise ValueError(f"server parameter {name} must be finite, got {value!r}")
        return number
    if not isinstance(value, str):
        raise ValueError(f"server parameter {name} must be a string, got {value!r}")
    return value


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"ball_decay=0.9"`` -> ``("ball_decay", 0.9)``; the ``server::`` prefix is accepted."""
    name, sep, raw = text.partition("=")
    name = name.strip().removeprefix("server::")
    if not sep or not name:
        raise ValueError(f"--param wants name=value, got {text!r}")
    return name, coerce(name, raw)


def load_config(path: str | Path) -> dict[str, Any]:
    """Read a JSON or TOML file of parameters (flat, or under a ``server`` table).

    The format follows the suffix (``.json``, ``.toml``); any other suffix is tried as JSON, then TOML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read config {str(p)!r}: {exc.strerror or exc}") from None
    data: Any = None
    errors = []
    order = ["toml"] if p.suffix == ".toml" else ["json"] if p.suffix == ".json" else ["json", "toml"]
    for fmt in order:
        try:
            data = json.loads(text) if fmt == "json" else tomllib.loads(text)
            break
        except ValueError as exc:  # JSONDecodeError and TOMLDecodeError are ValueErrors
            errors.append(f"{fmt}: {str(exc).splitlines()[0]}")
    if data is None:
        raise ValueError(f"config {str(p)!r} is not valid {' or '.join(order)} ({'; '.join(errors)})")
    if not isinstance(data, dict):
        raise ValueError(f"config {str(p)!r} must hold a table of name = value")
    if isinstance(data.get("server"), dict) and len(data) == 1:
        data = data["server"]
    out = {}
    for key, value in data.items():
        name = str(key).removeprefix("server::")
        try:
            out[name] = coerce(name, value)
        except ValueError as exc:
            raise ValueError(f"config {str(p)!r}: {exc}") from None
    return out


class ServerParams:
    """Attribute view of the parameter table: ``params.ball_decay``.

    >>> p = ServerParams({"ball_decay": 0.9})
    >>> p.ball_decay, p.player_decay
    (0.9, 0.4)
    >>> p.kickable_area
    1.085
    """

    __slots__ = tuple(DEFAULTS)

    def __init__(self, overrides: dict[str, Any] | None = None) -> None:
        for name, value in DEFAULTS.items():
            object.__setattr__(self, name, value)
        for name, value in (overrides or {}).items():
            object.__setattr__(self, name, coerce(name, value))
        if self.deterministic:
            for name in NOISE_PARAMS:
                object.__setattr__(self, name, 0.0)

    @classmethod
    def from_reply(cls, server_params: Mapping[str, Any] | None) -> ServerParams:
        """The parameters an init reply's ``server_params`` carries (the inverse of :meth:`as_dict`):
        its value for every name of the table, the default for a name it lacks.  Names the table does
        not know (a newer server's) are ignored; a value of the wrong type is a ValueError.  The values
        are taken as they are (the server has already applied ``deterministic``)."""
        self = cls.__new__(cls)
        for name, value in DEFAULTS.items():
            object.__setattr__(self, name, value)
        for name, value in (server_params or {}).items():
            if name in DEFAULTS:
                object.__setattr__(self, name, coerce(name, value))
        return self

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ServerParams is read-only; build a new one with overrides")

    def as_dict(self) -> dict[str, Any]:
        """The whole table, as the init reply carries it."""
        return {name: getattr(self, name) for name in DEFAULTS}

    # ---- derived quantities (not parameters of their own) ----
    @property
    def kickable_area(self) -> float:
        return self.player_size + self.ball_size + self.kickable_margin

    @property
    def half_time_cycles(self) -> int:
        """Cycles in a half; negative when time is ignored (``half_time < 0``)."""
        if self.half_time < 0:
            return -1
        return int(round(self.half_time * 1000 / self.simulator_step))

    def visible_angle_for(self, view: str) -> float:
        return {"narrow": self.visible_angle_narrow, "normal": self.visible_angle_normal,
                "wide": self.visible_angle_wide}[view]

    def see_interval_for(self, view: str) -> int:
        return {"narrow": self.see_interval_narrow, "normal": self.see_interval_normal,
                "wide": self.see_interval_wide}[view]
