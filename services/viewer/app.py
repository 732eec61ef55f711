"""``freekick view``: the web server of the viewer (aiohttp, one WebSocket per browser tab).

    freekick view --run R --connect E [--port 8080] [--host 127.0.0.1]   # a live run
    freekick view --follow PREFIX --connect E                            # the live runs of a study
    freekick view FILE [--port ...]                                      # a --record game log

The page (static/index.html, static/viewer.js, no build step) opens ``/ws``.  The server sends:

* ``{"t": "hello", "mode": "live"|"replay", "geometry": {...}, "run", ...}`` once;
* ``{"t": "frame", "cycle", "mode", "score", "ball", "players", "events", "trail"}`` (frames.py);
* live: ``{"t": "episode", ...}`` (episodes.py) on changes, at most once every :data:`PANEL_S`
  (a run plays some twenty episodes a second: faster, nobody could read the panel, and each update
  costs the browser a layout of the page), ``{"t": "status", "text", "run"}``.

Live frames go out at most ``--fps`` (default :data:`FPS`) times a second and only the newest: a
browser that cannot keep up loses frames (no queue).  A training run steps far faster than real
time, so more frames would not show more; what a frame costs is the browser's drawing, on the
run's CPUs (benchmarks/viewer.py).  Replay: the page sends ``{"cmd": "play"|"pause"}``, ``{"cmd": "step",
"n": +-k}``, ``{"cmd": "seek", "cycle": N}`` and ``{"cmd": "speed", "value": x}``; the server answers
with the frame now shown.

Binds 127.0.0.1 unless ``--host`` says otherwise; ``--port 0`` takes a free port.  The URL is printed
as ``VIEW http://HOST:PORT/`` on stdout.  Bad input (not a game log, a port in use, no router): one
line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from common.bus import add_bus_arguments, bus_config_from_args, close_quietly, open_session
from common.keys import check_run_id
from common.runtime import ArgumentParser, UsageError, run_cli, setup_logging
from services.viewer.frames import geometry
from services.viewer.gamelog import GameLog

PROG = "freekick view"
STATIC = Path(__file__).resolve().parent / "static"
FPS = 1.0   # live frames a second to each page (the default of --fps): a frame is some 1000 cycles after
            # the one before at a training run's pace (500 at 2 a second): another episode either way; each
            # costs the browser ~10 ms, and at 1 a second watching costs the run nothing measurable (2: 2-5%)
PANEL_S = 1.0   # the learners' panel (episode, outcome, policies) goes out at most once a second
MAX_SPEED = 64.0


def parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog=PROG, description="Watch a live run or a game log in the browser.")
    p.add_argument("file", nargs="?", default=None, help="a game log written by --record (replay mode)")
    p.add_argument("--run", default=None, help="the live run to watch")
    p.add_argument("--follow", default=None, metavar="PREFIX",
                   help="watch the live runs whose id starts with PREFIX, one after the other")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 = a free port)")
    p.add_argument("--wait", type=float, default=20.0, metavar="SECONDS",
                   help="after this long without the run, the page says it has not shown up (default 20)")
    p.add_argument("--fps", type=float, default=FPS, help=f"live frames a second to a page (default {FPS:g})")
    p.add_argument("--log-level", default=None)
    add_bus_arguments(p)
    return p


def _bind(host: str, port: int) -> socket.socket:
    if not 0 <= port <= 65535:
        raise UsageError(f"--port must be in 0..65535, got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        raise UsageError(f"--host {host!r}: {exc.strerror or exc}") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(addr)
    except OSError as exc:
        sock.close()
        reason = "in use" if exc.errno in (98, 48) else (exc.strerror or str(exc))
        raise UsageError(f"cannot listen on {host}:{port}: {reason}") from None
    sock.listen(64)
    sock.setblocking(False)
    return sock


async def _send(ws: web.WebSocketResponse, msg: dict[str, Any]) -> bool:
    if ws.closed:
        return False
    try:
        await ws.send_str(json.dumps(msg, separators=(",", ":")))
        return True
    except (ConnectionError, RuntimeError):
        return False


class LiveHub:
    """Live mode: one poller at :data:`FPS` pushes the newest state to every open page."""

    def __init__(self, source, fps: float = FPS) -> None:
        self.source, self.period = source, 1.0 / fps
        self.clients: dict[web.WebSocketResponse, asyncio.Event] = {}
        #: open pages that said they are hidden (a background tab, a minimised window): nothing is
        #: asked of the run for them until they are shown again
        self.hidden: set[web.WebSocketResponse] = set()
        self.latest: dict[str, tuple[int, dict]] = {}   # the newest frame / episode / status, numbered
        self._n = 0
        self._episode_at = 0.0   # when the panel was last sent (PANEL_S)

    def _set(self, name: str, msg: dict) -> None:
        self._n += 1
        self.latest[name] = (self._n, msg)

    async def run(self) -> None:
        while True:
            self.source.watch(self.watched)
            now = time.monotonic()
            p = self.source.poll(panel=now - self._episode_at >= PANEL_S)
            changed = False
            if p.frame is not None:
                self._set("frame", p.frame)
                changed = True
            if p.episode is not None:
                self._set("episode", p.episode)
                self._episode_at = now
                changed = True
            status = {"t": "status", "text": p.status, "run": p.run}
            if status != self.latest.get("status", (0, None))[1]:
                self._set("status", status)
                changed = True
            if changed:
                for ev in self.clients.values():
                    ev.set()
            await asyncio.sleep(self.period)

    @property
    def watched(self) -> bool:
        """Whether an open page is visible (only then the run is asked for its recent records)."""
        return len(self.clients) > len(self.hidden)

    def _page_says(self, ws: web.WebSocketResponse, msg: Any) -> None:
        """A page's ``{"cmd": "hide"}`` / ``{"cmd": "show"}`` (its visibility); anything else is ignored."""
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        if cmd == "hide":
            self.hidden.add(ws)
        elif cmd == "show":
            self.hidden.discard(ws)
            ev = self.clients.get(ws)
            if ev is not None:
                ev.set()

    async def serve(self, ws: web.WebSocketResponse) -> None:
        ev = asyncio.Event()
        ev.set()
        self.clients[ws] = ev
        reader = asyncio.ensure_future(_drain(ws, lambda msg: self._page_says(ws, msg)))
        sent: dict[str, int] = {}
        try:
            while not ws.closed and not reader.done():
                waiter = asyncio.ensure_future(ev.wait())
                await asyncio.wait({waiter, reader}, return_when=asyncio.FIRST_COMPLETED)
                waiter.cancel()
                ev.clear()
                if ws in self.hidden:
                    continue
                for name in ("status", "episode", "frame"):   # only the newest of each: a slow page drops
                    n, msg = self.latest.get(name, (0, None))
                    if msg is not None and sent.get(name) != n:
                        sent[name] = n
                        if not await _send(ws, msg):
                            return
        finally:
            self.clients.pop(ws, None)
            self.hidden.discard(ws)
            reader.cancel()


async def _drain(ws: web.WebSocketResponse, on_message=None) -> None:
    """Read a live page's messages until it closes, handing each JSON text to ``on_message``
    (a message that is not JSON, or too long, is ignored: the page is not trusted)."""
    async for msg in ws:
        if msg.type in (WSMsgType.ERROR, WSMsgType.CLOSE):
            return
        if on_message is not None and msg.type == WSMsgType.TEXT and len(msg.data) <= 256:
            try:
                on_message(json.loads(msg.data))
            except ValueError:
                continue


class ReplaySession:
    """Replay mode, one per page: its own cursor, play/pause, step, seek and speed."""

    def __init__(self, log: GameLog, ws: web.WebSocketResponse) -> None:
        self.log, self.ws = log, ws
        self.i, self.playing, self.speed = 0, False, 1.0
        self.step_s = float(log.header.get("server_params", {}).get("simulator_step", 100)) / 1000.0

    def control(self, msg: dict[str, Any]) -> None:
        cmd = msg.get("cmd")
        last = len(self.log) - 1
        if cmd == "play":
            self.playing = self.i < last
        elif cmd == "pause":
            self.playing = False
        elif cmd == "step":
            n = msg.get("n", 1)
            self.playing = False
            self.i = max(0, min(last, self.i + (int(n) if isinstance(n, (int, float)) else 1)))
        elif cmd == "seek":
            if isinstance(msg.get("cycle"), (int, float)):
                self.i = self.log.index_of(int(msg["cycle"]))
            elif isinstance(msg.get("index"), (int, float)):
                self.i = max(0, min(last, int(msg["index"])))
        elif cmd == "speed" and isinstance(msg.get("value"), (int, float)):
            self.speed = max(1.0 / MAX_SPEED, min(MAX_SPEED, float(msg["value"])))

    async def run(self) -> None:
        await _send(self.ws, self.log.frame(self.i))
        inbox: asyncio.Queue = asyncio.Queue()
        reader = asyncio.ensure_future(self._read(inbox))
        try:
            while not self.ws.closed and not reader.done():
                timeout = self.step_s / self.speed if self.playing else None
                try:
                    msg = await asyncio.wait_for(inbox.get(), timeout)
                except TimeoutError:
                    msg = None
                if msg is None:
                    if self.i >= len(self.log) - 1:
                        self.playing = False
                        continue
                    self.i += 1
                else:
                    if msg == "closed":
                        return
                    self.control(msg)
                out = self.log.frame(self.i)
                out["playing"], out["speed"] = self.playing, self.speed
                if not await _send(self.ws, out):
                    return
        finally:
            reader.cancel()

    async def _read(self, inbox: asyncio.Queue) -> None:
        async for msg in self.ws:
            if msg.type == WSMsgType.TEXT:
                try:
                    data = json.loads(msg.data)
                except ValueError:
                    continue
                if isinstance(data, dict):
                    inbox.put_nowait(data)
            elif msg.type in (WSMsgType.ERROR, WSMsgType.CLOSE):
                break
        inbox.put_nowait("closed")


def make_app(hello: dict[str, Any], hub: LiveHub | None = None, log: GameLog | None = None) -> web.Application:
    app = web.Application()

    async def index(request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def ws_handler(request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=20.0, max_msg_size=1 << 16)
        await ws.prepare(request)
        await _send(ws, hello)
        if hub is not None:
            await hub.serve(ws)
        elif log is not None:
            await ReplaySession(log, ws).run()
        return ws

    app.router.add_get("/", index)
    app.router.add_get("/ws", ws_handler)
    app.router.add_static("/static/", STATIC)
    return app


async def _serve(app: web.Application, sock: socket.socket, url: str, hub: LiveHub | None) -> None:
    runner = web.AppRunner(app, access_log=None)
    await runner.setup()
    await web.SockSite(runner, sock).start()
    print(f"VIEW {url}", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    poller = asyncio.ensure_future(hub.run()) if hub is not None else None
    try:
        await stop.wait()
    finally:
        if poller is not None:
            poller.cancel()
        await runner.cleanup()


def main(argv: list[str] | None = None) -> int:
    def run() -> int:
        ns = parser().parse_args(argv)
        setup_logging("services.viewer", ns.log_level)
        live = ns.run is not None or ns.follow is not None
        if ns.file is not None and live:
            raise UsageError("give a game log FILE or a live --run/--follow, not both")
        if ns.file is None and not live:
            raise UsageError("give a game log FILE, or --run R (or --follow PREFIX) with --connect E")
        if ns.run is not None and ns.follow is not None:
            raise UsageError("--run and --follow exclude each other")
        if not 0.5 <= ns.fps <= 60:
            raise UsageError(f"--fps must be in 0.5..60, got {ns.fps:g}")
        for name, val in (("--run", ns.run), ("--follow", ns.follow and ns.follow + "x")):
            if val is not None:
                try:
                    check_run_id(val)
                except ValueError as exc:
                    raise UsageError(f"{name}: {exc}") from None
        log = hub = session = source = None
        if ns.file is not None:
            try:
                log = GameLog.open(ns.file)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
            hello = {"t": "hello", "mode": "replay", "run": log.header.get("run"), "file": str(ns.file),
                     "geometry": geometry(log.header.get("server_params")), "count": len(log),
                     "first_cycle": log.cycles[0], "last_cycle": log.cycles[-1]}
        sock = _bind(ns.host, ns.port)
        try:
            if live:
                from services.viewer.live import LiveSource

                cfg = bus_config_from_args(ns)
                endpoint = ", ".join(cfg.connect or cfg.listen) or "the bus"
                session = open_session(cfg, wait_s=ns.connect_wait)
                source = LiveSource(session, endpoint, run=ns.run, prefix=ns.follow, wait_s=ns.wait)
                hub = LiveHub(source, ns.fps)
                hello = {"t": "hello", "mode": "live", "run": ns.run, "follow": ns.follow, "endpoint": endpoint,
                         "geometry": geometry()}
            host = sock.getsockname()[0]
            shown = f"[{host}]" if ":" in host else host
            url = f"http://{shown}:{sock.getsockname()[1]}/"
            asyncio.run(_serve(make_app(hello, hub, log), sock, url, hub))
        finally:
            if source is not None:
                source.close()
            close_quietly(session)
            sock.close()
        return 0

    return run_cli(PROG, run)


if __name__ == "__main__":
    sys.exit(main())
