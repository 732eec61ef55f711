"""``python -m sim_server.replay FILE [--run R --connect E] [--speed X] [--summary] [--rcg OUT.rcg]``

Plays a game log written by ``--record`` back on ``fk/{run}/monitor`` (the run of the log unless
``--run`` says otherwise), one record every ``simulator_step / speed`` ms (``--speed 0``: as fast as
possible), or with ``--summary`` prints what the log holds (cycles, score, modes, events) and exits,
or with ``--rcg OUT.rcg`` writes it in rcssserver's game-log format (sim_server/rcg.py; ``--rcg-version``
5 or 6, default 6) and exits.
"""

from __future__ import annotations

import collections
import sys
import time
from typing import Any

from common.bus import add_bus_arguments, bus_config_from_args, close_quietly, open_session
from common.keys import Keys, check_run_id
from common.protocol import encode
from common.runtime import ArgumentParser, UsageError, run_cli, setup_logging, stop_event
from sim_server.rcg import export
from sim_server.record import read_log

PROG = "sim_server.replay"


def summarise(header: dict[str, Any], records) -> dict[str, Any]:
    """Counts over a log: cycles, first and last cycle, final score, cycles per mode, events by type."""
    modes: collections.Counter = collections.Counter()
    events: collections.Counter = collections.Counter()
    n, first, last, score = 0, None, None, {"l": 0, "r": 0}
    for rec in records:
        n += 1
        cyc = rec.get("cycle")
        first = cyc if first is None else first
        last = cyc
        modes[str(rec.get("mode"))] += 1
        if isinstance(rec.get("score"), dict):
            score = rec["score"]
        for e in rec.get("events") or []:
            if isinstance(e, dict):
                events[str(e.get("type"))] += 1
    return {"run": header.get("run"), "started": header.get("started"), "records": n, "first_cycle": first,
            "last_cycle": last, "score": score, "modes": dict(modes), "events": dict(events)}


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog=PROG, description="Play a freekick game log back on the monitor key, or summarise it.")
    p.add_argument("file", help="game log written by python -m sim_server --record FILE")
    p.add_argument("--run", default=None, help="run id to publish under (default: the log's run)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (0 = as fast as possible)")
    p.add_argument("--summary", action="store_true", help="print a summary and exit")
    p.add_argument("--rcg", default=None, metavar="OUT.rcg", help="write the log as an rcssserver .rcg file and exit")
    p.add_argument("--rcg-version", type=int, default=6, choices=(5, 6), help="rcg format version (default 6)")
    p.add_argument("--log-level", default=None)
    add_bus_arguments(p)

    def run() -> int:
        ns = p.parse_args(argv)
        if ns.speed < 0 or ns.speed != ns.speed:
            raise UsageError("--speed must be >= 0")
        try:
            header, records = read_log(ns.file)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if ns.rcg is not None:
            try:
                n = export(header, records, ns.rcg, ns.rcg_version)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
            print(f"wrote {n} cycles to {ns.rcg} (rcg v{ns.rcg_version})")
            return 0
        if ns.summary:
            s = summarise(header, records)
            print(f"run {s['run']} started {s['started']}: {s['records']} records, cycles "
                  f"{s['first_cycle']}..{s['last_cycle']}, score l {s['score'].get('l')} r {s['score'].get('r')}")
            print("modes: " + ", ".join(f"{m} {c}" for m, c in sorted(s["modes"].items())))
            print("events: " + (", ".join(f"{e} {c}" for e, c in sorted(s["events"].items())) or "none"))
            return 0
        run_id = ns.run or header.get("run")
        try:
            check_run_id(run_id)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        cfg = bus_config_from_args(ns)
        setup_logging(PROG, ns.log_level)
        stop = stop_event()
        step_ms = (header.get("server_params") or {}).get("simulator_step", 100)
        period = step_ms / 1000.0 / ns.speed if ns.speed > 0 else 0.0
        session = open_session(cfg, wait_s=ns.connect_wait)
        try:
            pub = session.declare_publisher(Keys(run_id).monitor)
            print(f"READY {run_id}", flush=True)
            next_t = time.monotonic()
            sent = 0
            for rec in records:
                if stop.is_set():
                    break
                pub.put(encode(rec))
                sent += 1
                if period:
                    next_t += period
                    delay = next_t - time.monotonic()
                    if delay > 0 and stop.wait(delay):
                        break
            print(f"DONE {sent} records", flush=True)
            pub.undeclare()
        finally:
            close_quietly(session)
        return 0

    return run_cli(PROG, run)


if __name__ == "__main__":
    sys.exit(main())
