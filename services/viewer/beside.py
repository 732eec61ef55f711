"""Start the viewer beside a run: what ``freekick train --view`` and ``freekick reproduce --view`` call.

The viewer is its own process (a slow browser or the web server's work never shares the run's
interpreter), connected as a client to the run's router, on a free loopback port; it dies with its
parent (die_with_parent) and is stopped with :func:`common.runtime.stop_processes`.
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import time
from pathlib import Path

from common.runtime import die_with_parent

REPO = Path(__file__).resolve().parents[2]


class ViewerError(Exception):
    """The viewer did not start (one line)."""


def start_beside(run: str | None, endpoint: str, lowlatency: bool = False, follow: str | None = None,
                 port: int = 0, timeout: float = 30.0, bus_args: tuple[str, ...] | list[str] = ()
                 ) -> tuple[subprocess.Popen, str]:
    """Start ``freekick view`` for ``run`` (or the runs whose id starts with ``follow``) on the router
    at ``endpoint``; returns the process and the page's URL once it serves.  ``lowlatency`` must be
    the router's setting (zenoh needs every node of a link to agree); ``bus_args`` are further bus
    flags, such as the ``--auth-file`` of an observer on a secured bus."""
    target = ["--run", run] if run is not None else ["--follow", str(follow)]
    cmd = [sys.executable, "-m", "services.viewer", *target, "--connect", endpoint, "--port", str(port),
           *(["--lowlatency"] if lowlatency else []), *bus_args]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True,
                            preexec_fn=die_with_parent)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if sel.select(timeout=max(0.0, min(0.5, deadline - time.monotonic()))):
                line = proc.stdout.readline()
                if line.startswith("VIEW "):
                    return proc, line.split()[1]
                if not line and proc.poll() is not None:
                    raise ViewerError(f"the viewer exited with code {proc.returncode}")
            elif proc.poll() is not None:
                raise ViewerError(f"the viewer exited with code {proc.returncode}")
        proc.kill()
        raise ViewerError(f"the viewer did not start within {timeout:g} s")
    finally:
        sel.close()
