"""Shared fixtures: a real zenoh router process on a free loopback port, and OS-process spawning."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from common.bus import free_tcp_port

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path:
    """The shared/ folder beside the checkout (CI lays a copy there)."""
    env = os.environ.get("FK_SHARED_DIR")
    candidates = [Path(env)] if env else []
    candidates += [REPO.parent / "shared", Path.cwd().parent / "shared", Path("/work/shared")]
    for c in candidates:
        if (c / "datasets").is_dir():
            return c
    raise RuntimeError("shared/ with datasets/ not found beside the checkout; set FK_SHARED_DIR")


@pytest.fixture(scope="session")
def shared_datasets() -> Path:
    return shared_dir() / "datasets"


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


class Spawner:
    """Starts OS processes for a test and kills whatever is left at teardown."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def __call__(self, *args: str, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw) -> subprocess.Popen:
        cmd = [sys.executable, *args]
        p = subprocess.Popen(cmd, stdout=stdout, stderr=stderr, text=True, env=child_env(), cwd=REPO, **kw)
        self.procs.append(p)
        return p

    def module(self, module: str, *args: str, **kw) -> subprocess.Popen:
        return self("-m", module, *args, **kw)

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 5
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


@pytest.fixture
def spawn() -> Iterator[Spawner]:
    s = Spawner()
    try:
        yield s
    finally:
        s.close()


def wait_ready(proc: subprocess.Popen, token: str = "READY", timeout: float = 15.0) -> str:
    """Read ``proc``'s stdout until a line starting with ``token``; fail the test on timeout or exit."""
    deadline = time.monotonic() + timeout
    seen: list[str] = []
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([proc.stdout], [], [], min(left, 0.2))
        if ready:
            line = proc.stdout.readline()
            if line.startswith(token):
                return line.strip()
            if line:
                seen.append(line)
                continue
        if proc.poll() is not None:
            raise AssertionError(f"process exited with {proc.returncode} before {token}: {proc.stderr.read()}")
    raise AssertionError(f"no {token} line within {timeout} s; got {''.join(seen)!r}")


@pytest.fixture
def router(spawn: Spawner) -> str:
    """A real zenoh router (``python -m common.router``) on a free loopback port; returns its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = spawn("-m", "common.router", "--listen", endpoint)
    wait_ready(proc)
    return endpoint
