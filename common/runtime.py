"""Process plumbing shared by every service: logging, stop signals, CLI error handling."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable

from common.bus import BusError

_FORMAT = "%(asctime)s %(name)s %(levelname)s %(message)s"


def setup_logging(name: str, level: str | None = None) -> logging.Logger:
    """Configure the root logger once (level from ``level``, else ``$FK_LOG_LEVEL``, else WARNING)."""
    lvl = (level or os.environ.get("FK_LOG_LEVEL") or "WARNING").upper()
    logging.basicConfig(level=getattr(logging, lvl, logging.WARNING), format=_FORMAT, stream=sys.stderr)
    return logging.getLogger(name)


def stop_event() -> threading.Event:
    """An Event that is set on SIGINT or SIGTERM (so the main loop can close its session and exit 0)."""
    ev = threading.Event()

    def handler(signum: int, frame: object) -> None:
        ev.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass
    return ev


class UsageError(Exception):
    """Bad input given by the user; printed as one line, exit code 2."""


def run_cli(prog: str, main: Callable[[], int | None]) -> int:
    """Run ``main`` and turn user-facing errors into one line on stderr and exit code 2."""
    try:
        rc = main()
        return 0 if rc is None else int(rc)
    except (BusError, UsageError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def die_with_parent() -> None:
    """``preexec_fn`` for children: deliver SIGTERM to the child when its parent dies (Linux prctl).

    A study or launcher killed with SIGKILL then leaves no orphan processes behind.  A no-op where
    prctl is unavailable.
    """
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def stop_processes(procs, wait_s: float = 5.0) -> None:
    """Stop child processes: close their stdin (a child may wait on it), SIGTERM the ones still
    running, wait for all within ``wait_s`` in total, SIGKILL what is left (bounded)."""
    procs = list(procs)
    for p in procs:
        if p.stdin:
            try:
                p.stdin.close()
            except OSError:
                pass
        if p.poll() is None:
            try:
                p.terminate()
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + wait_s
    for p in procs:
        try:
            p.wait(timeout=max(0.05, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)
