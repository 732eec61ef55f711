"""``python -m sim_server``: the simulation server process.

    python -m sim_server --run R --connect tcp/127.0.0.1:7447 [--synch | --realtime] [--seed N]
        [--deterministic] [--fullstate] [--record FILE] [--config FILE] [--param name=value ...]
        [--mode client|peer|router] [--listen ENDPOINT] [--games N [--game-seeds S0,S1,...]]

Parameters: the table's defaults, then ``--config`` (JSON or TOML), then every ``--param``, then
the flags (``--synch``/``--realtime`` set synch_mode, ``--fullstate``, ``--deterministic``,
``--seed``).  With ``--mode router --listen E`` the server's own session hosts the router; with
``--mode peer --listen E`` the clients connect to it directly (a peer star).  Once it serves it declares
the liveliness token ``fk/{run}/alive/server`` (the clients notice a lost server by it; it is no
participant: the server's ``alive/*`` subscriber ignores it).  ``--games N`` runs N independent games
in lockstep over the batch keys (sim_server.batch, docs/protocol-extensions.md): game k is seeded with
``--game-seeds``' k-th value, or with the seed + k (``--seed`` or the ``seed`` parameter; without
one every game draws its own random seed).  Prints ``READY <run>``
on stdout once it serves; exits 0 on SIGINT/SIGTERM, 2 with one line on bad input.
"""

from __future__ import annotations

import argparse
import os
import sys

from common.batch import check_games
from common.bus import (
    add_bus_arguments,
    bus_config_from_args,
    close_quietly,
    declare_token,
    open_session,
    undeclare_all,
)
from common.keys import Keys, check_run_id, parse_player_id
from common.runtime import ArgumentParser, UsageError, run_cli, setup_logging, stop_event
from sim_server.params import ServerParams, load_config, parse_assignment

PROG = "sim_server"


def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog=PROG, description="freekick simulation server (rcssserver 19 model over zenoh)")
    p.add_argument("--run", default=os.environ.get("FK_RUN"), help="run id (default $FK_RUN)")
    sync = p.add_mutually_exclusive_group()
    sync.add_argument("--synch", dest="synch", action="store_true", default=None,
                      help="synchronous lockstep (the default)")
    sync.add_argument("--realtime", dest="synch", action="store_false", help="step every simulator_step ms")
    p.add_argument("--seed", type=int, default=None, help="seed of the random generator")
    p.add_argument("--deterministic", action="store_true", help="zero every noise (kick, movement, self)")
    p.add_argument("--fullstate", action="store_true", help="add exact global state to every sense")
    p.add_argument("--record", metavar="FILE", default=None, help="write a game log (msgpack, one record a cycle)")
    p.add_argument("--config", metavar="FILE", default=None, help="JSON or TOML file of server parameters")
    p.add_argument("--param", metavar="NAME=VALUE", action="append", default=[],
                   help="override one server parameter (repeatable)")
    p.add_argument("--wait-for", metavar="IDS", default="",
                   help="comma-separated participants (trainer, l1, ..., r11) the run starts with: hold at "
                        "cycle 0, drawing nothing, until every one of them has joined (a reproducible start)")
    p.add_argument("--require-token", action="store_true",
                   help="admit only clients that ask for a join token and attach it to every cmd (refuses "
                        "PROTOCOL.md-only clients; docs/protocol-extensions.md)")
    p.add_argument("--max-cycles", type=int, default=None, help="stop after this many steps (benchmarks, tests)")
    p.add_argument("--games", default=None, metavar="N",
                   help="run N independent games in lockstep over the batch keys (docs/protocol-extensions.md)")
    p.add_argument("--game-seeds", default=None, metavar="S0,S1,...",
                   help="with --games: each game's seed (default: the seed + k for game k)")
    p.add_argument("--log-level", default=None)
    add_bus_arguments(p)
    return p


def parse_games(games: str | None, seeds: str | None, params: ServerParams) -> list[int | None] | None:
    """The seed of every game of ``--games`` (None: the one game of PROTOCOL.md); ValueError naming
    the flag."""
    if games is None:
        if seeds is not None:
            raise ValueError("--game-seeds needs --games")
        return None
    try:
        n = int(games)
    except ValueError:
        raise ValueError(f"--games must be an integer, got {games!r}") from None
    n = check_games(n)
    if seeds is None:
        base = params.seed if params.seed >= 0 else None
        return [None if base is None else base + k for k in range(n)]
    try:
        values = [int(t) for t in seeds.split(",")]
    except ValueError:
        raise ValueError(f"--game-seeds must be comma-separated integers, got {seeds!r}") from None
    if len(values) != n or any(v < 0 for v in values):
        raise ValueError(f"--game-seeds needs {n} seeds >= 0 (one per game of --games), got {seeds!r}")
    return values


def params_from_args(ns: argparse.Namespace) -> ServerParams:
    """The parameter table for parsed flags; ValueError (one line) when anything is invalid."""
    values: dict = {}
    if ns.config:
        values.update(load_config(ns.config))
    for assignment in ns.param:
        name, value = parse_assignment(assignment)
        values[name] = value
    if ns.synch is not None:
        values["synch_mode"] = ns.synch
    if ns.fullstate:
        values["fullstate"] = True
    if ns.deterministic:
        values["deterministic"] = True
    if ns.seed is not None:
        values["seed"] = ns.seed
    params = ServerParams(values)
    if params.simulator_step <= 0:
        raise ValueError("simulator_step must be positive")
    if params.synch_timeout_ms <= 0:
        raise ValueError("synch_timeout_ms must be positive")
    return params


def parse_wait_for(text: str) -> frozenset[str]:
    """``--wait-for trainer,l1,l2``: the ids, each ``trainer`` or a player id; ValueError naming a bad one."""
    ids = frozenset(t.strip() for t in text.split(",") if t.strip())
    for pid in sorted(ids):
        if pid != "trainer" and parse_player_id(pid) is None:
            raise ValueError(f"--wait-for: {pid!r} is neither 'trainer' nor a player id such as l1 or r2")
    return ids


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = build_parser().parse_args(argv)
        if not ns.run:
            raise UsageError("--run RUN is required (or set FK_RUN)")
        try:
            check_run_id(ns.run)
            params = params_from_args(ns)
            wait_for = parse_wait_for(ns.wait_for)
            game_seeds = parse_games(ns.games, ns.game_seeds, params)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if ns.max_cycles is not None and ns.max_cycles < 0:
            raise UsageError("--max-cycles must be >= 0")
        cfg = bus_config_from_args(ns)
        setup_logging(PROG, ns.log_level)
        stop = stop_event()
        session = open_session(cfg, wait_s=ns.connect_wait)
        server = token = None
        try:
            from sim_server.server import SimServer

            try:
                server = SimServer(session, ns.run, params, record=ns.record, wait_for=wait_for,
                                   require_token=ns.require_token, game_seeds=game_seeds)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
            # the server's presence, once it serves: the clients follow this token and rejoin when
            # it is back after vanishing (a router outage, a server started again); no participant
            token = declare_token(session, Keys(ns.run).alive_server)
            print(f"READY {ns.run}", flush=True)
            server.run(stop, max_cycles=ns.max_cycles)
        finally:
            undeclare_all([token] if token is not None else [])
            if server is not None:
                server.close()
            close_quietly(session)
        return 0

    return run_cli(PROG, run)


if __name__ == "__main__":
    sys.exit(main())
