"""Process plumbing shared by every service: logging, stop signals, and the one CLI error path.

The CLI error path: every command (``freekick ...``, ``featsel ...``, each ``python -m`` entry
point) parses with :class:`ArgumentParser` and runs its body under :func:`run_cli`.  Bad input of
any kind (an unknown flag, a bad value, a :class:`UsageError` raised by the command, such as
``services.run_config.ConfigError``) is printed as one line ``prog: error: message`` on stderr
and the command exits with code 2: no usage dump, no traceback.
"""

from __future__ import annotations

import argparse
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
    """Bad input given by the user; printed as one line, exit code 2.

    ``prog`` names the (sub)command the error is about when it is not the one ``run_cli`` runs
    (an argparse subcommand such as ``featsel select``).
    """

    def __init__(self, message: object, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


def error_line(prog: str, message: object) -> str:
    """The one error format of every command: ``prog: error: message``, on one line."""
    return f"{prog}: error: {' '.join(str(message).split())}"


def print_error(prog: str, message: object) -> None:
    print(error_line(prog, message), file=sys.stderr)


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors raise :class:`UsageError` instead of printing the usage and exiting.

    Parse inside :func:`run_cli` (it prints the one line and returns 2).  Subparsers made by
    ``add_subparsers`` are of this class too (argparse's default ``parser_class``).
    """

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message, prog=self.prog)


def run_cli(prog: str, main: Callable[[], int | None],
            errors: tuple[type[BaseException], ...] = ()) -> int:
    """Run ``main`` and turn user-facing errors into one line on stderr and exit code 2.

    User-facing errors: :class:`UsageError` (and subclasses), :class:`common.bus.BusError`, and the
    command's own ``errors``.  ``--help`` still prints the help and exits 0 (argparse's SystemExit).
    Output piped into a reader that has gone (``... | head``) ends the command quietly with 141, as a
    shell's SIGPIPE would.
    """
    try:
        rc = main()
        return 0 if rc is None else int(rc)
    except UsageError as exc:
        print_error(exc.prog or prog, exc)
        return 2
    except (BusError, *errors) as exc:
        print_error(prog, exc)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the interpreter would flush stdout again at exit and fail once more: point it at /dev/null
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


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
