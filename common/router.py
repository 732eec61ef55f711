"""``freekick router``: a zenoh router hosted in a Python process (zenoh's router mode).

Usable standalone (``freekick router --listen tcp/127.0.0.1:7447``), by tests, and embedded by
the launcher (:func:`start_router`).  Prints ``READY <endpoints>`` on stdout once it listens.

``--auth-users FILE`` (or ``FK_AUTH_USERS``): admit only the users of that usrpwd dictionary and
enforce the ACL :func:`common.auth.acl_for` derives from their names; without it the router is open.
``--auth-file`` is what it presents when it links to other routers; ``--bus-config`` a base zenoh config.
``--tls-dir DIR``: a mutual-TLS bundle (:mod:`common.tls`); the router's own (``DIR/router``) makes it
listen on ``tls/`` endpoints only, require a client certificate signed by the run's CA and enforce the
ACL by certificate common names.
``--auth-create RUNS`` (with ``--auth-users``) first writes credentials for every role of those runs
into the users file's directory, keeping the passwords of users already there (docker compose: the
router fills the shared ``auth`` volume its clients read).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import zenoh

from common.auth import RUN_ROLES, USERS_FILE, AuthError, BusAuth, CredentialStore
from common.bus import (
    BusConfig,
    add_auth_arguments,
    base_config_from_args,
    bus_auth_from_args,
    bus_tls_from_args,
    close_quietly,
    insecure_from_args,
    open_session,
)
from common.runtime import ArgumentParser, UsageError, run_cli, setup_logging, stop_event
from common.tls import BusTls

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def start_router(listen: list[str], connect: list[str] | None = None, multicast: bool = False,
                 lowlatency: bool = False, auth: BusAuth | None = None,
                 base_config: str | None = None, tls: BusTls | None = None) -> zenoh.Session:
    """Open a router-mode session listening on ``listen``; raises BusError (e.g. port in use)."""
    cfg = BusConfig(mode="router", listen=list(listen), connect=list(connect or []), multicast=multicast,
                    lowlatency=lowlatency, auth=auth, base_config=base_config, tls=tls)
    return open_session(cfg, wait_s=0)


def create_credentials(users_file: str | None, runs: str) -> None:
    """``--auth-create``: every role of ``runs`` in the store that holds ``users_file``."""
    if not users_file:
        raise UsageError("--auth-create needs --auth-users FILE (where the users go)")
    path = Path(users_file)
    if path.name != USERS_FILE:
        raise UsageError(f"--auth-create: the users file must be named {USERS_FILE}, got {path.name}")
    try:
        CredentialStore.create(path.parent, {r.strip(): RUN_ROLES for r in runs.split(",") if r.strip()}, keep=True)
    except AuthError as exc:
        raise UsageError(str(exc)) from None


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="freekick router", description="Run a zenoh router in this process.")
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                        help=f"endpoint to listen on (repeatable; default {DEFAULT_LISTEN})")
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                        help="other routers to connect to (repeatable)")
    parser.add_argument("--multicast-scouting", action="store_true", help="enable multicast scouting")
    parser.add_argument("--lowlatency", action="store_true", help="zenoh lowlatency transport")
    parser.add_argument("--log-level", default=None)
    add_auth_arguments(parser)
    parser.add_argument("--auth-create", default=None, metavar="RUNS",
                        help="write credentials for every role of these runs (comma-separated) beside --auth-users")

    def run() -> int:
        ns = parser.parse_args(argv)
        setup_logging("router", ns.log_level)
        stop = stop_event()
        listen = ns.listen or [DEFAULT_LISTEN]
        if ns.auth_create and not insecure_from_args(ns):
            create_credentials(ns.auth_users or os.environ.get("FK_AUTH_USERS"), ns.auth_create)
        session = start_router(listen, ns.connect, ns.multicast_scouting, ns.lowlatency, bus_auth_from_args(ns),
                               base_config_from_args(ns), bus_tls_from_args(ns))
        try:
            print("READY " + " ".join(listen), flush=True)
            while not stop.wait(0.5):
                pass
        finally:
            close_quietly(session)
        return 0

    return run_cli("freekick router", run)


if __name__ == "__main__":
    sys.exit(main())
