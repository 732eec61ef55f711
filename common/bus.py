"""The zenoh layer every process stands on: configuration, sessions, liveliness.

One visible place builds the zenoh configuration (:func:`zenoh_config`); processes take the
same flags (:func:`add_bus_arguments`): ``--connect``, ``--listen``, ``--mode`` and
``--multicast-scouting`` (multicast scouting is off unless asked, so nothing leaves loopback by
accident).  :func:`open_session` retries a client's connection for a bounded time, so services
started before their router (docker compose) come up once it does.

Authentication (:mod:`common.auth`): ``--auth-file FILE`` is who this process is (zenoh usrpwd user and
password, presented when it connects); ``--auth-users FILE`` makes a process that accepts connections
admit only those users and enforce the run's ACL.  ``--insecure-bus`` says explicitly that this process
uses an open bus (it ignores ``FK_AUTH_FILE``/``FK_AUTH_USERS``; ``FK_INSECURE_BUS=1`` does the same).

Mutual TLS (:mod:`common.tls`, the multi-machine alternative): ``--tls-dir DIR`` is this process's
certificate bundle (CN ``<run>.<role>``), presented when it connects over ``tls/``; a process that
listens (on ``tls/`` only) presents the same certificate, requires ``enable_mtls`` of the others and
enforces the ACL of its bundle's ``clients.txt`` by certificate common names (the peer ACL for a peer
that also connects out, as with ``--auth-users``).

``--bus-config FILE`` (or ``ZENOH_CONFIG``): a zenoh configuration (JSON5) as the base.  The project's
settings are applied on top of it, so they win: the mode, scouting, retry, open timeout, gossip (peer
mode), lowlatency/QoS (with ``--lowlatency``), the lease (with ``--lease-ms``), the auth keys (with
``--auth-file``/``--auth-users``), the TLS keys (with ``--tls-dir``), and the connect/listen endpoints
when given (without a base file, none given means none).  Everything else (buffer sizes, ...) comes
from the file.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import zenoh

from common.auth import AuthError, BusAuth, load_bus_auth
from common.tls import BusTls, load_bus_tls

log = logging.getLogger(__name__)

MODES = ("client", "peer", "router")
_ENDPOINT = re.compile(r"^(?P<proto>tcp|udp|tls|quic|ws|unixsock-stream)/(?P<addr>[^?#]+)(?:[?#].*)?$")
_HOSTPORT = re.compile(r"^(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>\d{1,5})$")
#: zenoh's runtime for the processes of a run (the ``ZENOH_RUNTIME`` environment variable, RON syntax,
#: read once when a process first opens a session): one application worker and one tx worker, the
#: receive, network and accept pools handed over to the application pool, instead of two threads per
#: pool.  Fewer threads to hand a message between: a pinned ping-pong costs 18-22 instead of 23-24 us
#: of CPU per round trip, and a study slice ran 8% faster (docs/reproduce.md).  A user's own
#: ``ZENOH_RUNTIME`` wins.
LEAN_RUNTIME = ("(rx: (handover: app), net: (handover: app), acc: (handover: app), "
                "app: (worker_threads: 1), tx: (worker_threads: 1))")


def lean_runtime_env(env: dict[str, str]) -> dict[str, str]:
    """``env`` with :data:`LEAN_RUNTIME` as ``ZENOH_RUNTIME`` unless it sets one already."""
    env.setdefault("ZENOH_RUNTIME", LEAN_RUNTIME)
    return env


#: reconnect fast after a router restart (REFERENCE-zenoh.md section 4: outage <= 0.5 s after it is back)
FAST_RETRY = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}


class BusError(Exception):
    """A bus problem with a one-line message meant for the user (bad endpoint, port in use, no router)."""


def parse_endpoint(text: str) -> str:
    """Validate a zenoh endpoint such as ``tcp/127.0.0.1:7447`` and return it; raise BusError if malformed."""
    if not isinstance(text, str):
        raise BusError(f"malformed endpoint {text!r}")
    text = text.strip()
    m = _ENDPOINT.match(text)
    if not m:
        raise BusError(f"malformed endpoint {text!r}: expected <protocol>/<host>:<port>, e.g. tcp/127.0.0.1:7447")
    if m.group("proto") != "unixsock-stream":
        hp = _HOSTPORT.match(m.group("addr"))
        if not hp:
            raise BusError(f"malformed endpoint {text!r}: expected <host>:<port> after {m.group('proto')}/")
        port = int(hp.group("port"))
        if port > 65535:
            raise BusError(f"malformed endpoint {text!r}: port {port} is not in 0..65535")
    return text


def _split_endpoints(values: Iterable[str] | str | None) -> list[str]:
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    out: list[str] = []
    for v in values:
        out.extend(p for p in (s.strip() for s in str(v).split(",")) if p)
    return [parse_endpoint(e) for e in out]


@dataclass(slots=True)
class BusConfig:
    """How a process joins the bus.

    Parameters
    ----------
    mode : {"client", "peer", "router"}
        zenoh mode.  ``router`` hosts a router inside this process's own session.
    connect, listen : list of str
        zenoh endpoints.  A connecting peer or client listens nowhere (``listen=[]``), which keeps
        a peer star a star (REFERENCE-zenoh.md pitfall 3).
    multicast : bool
        Multicast scouting (off by default: explicit endpoints only).
    lowlatency : bool
        ``transport.unicast.lowlatency`` with QoS off; every node of a link must agree.
    lease_ms : int or None
        Transport lease; a frozen process's liveliness token vanishes after about this long.
    base_config : str or None
        A zenoh configuration file (JSON5) the project's settings are applied on top of.
    auth : BusAuth or None
        usrpwd credentials and, for a process that accepts connections, its users and ACL.
    tls : BusTls or None
        mutual TLS: the certificate this process presents and the CNs it admits when it listens.
    shared_memory : bool
        zenoh's shared-memory transport (off unless asked for: each sending process otherwise maps a
        16 MB segment that its receivers lock and never free, and payloads over 3 kB bypass the
        receive-size limit; REFERENCE-zenoh.md).
    """

    mode: str = "client"
    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    multicast: bool = False
    lowlatency: bool = False
    lease_ms: int | None = None
    base_config: str | None = None
    auth: BusAuth | None = None
    shared_memory: bool = False
    tls: BusTls | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise BusError(f"unknown zenoh mode {self.mode!r}: use one of {', '.join(MODES)}")
        self.connect = _split_endpoints(self.connect)
        self.listen = _split_endpoints(self.listen)
        if self.mode == "client" and not self.connect and not self.base_config:
            raise BusError("client mode needs --connect ENDPOINT (or ZENOH_CONNECT)")
        if self.tls is not None and self.listen:
            # a tcp/ endpoint beside the tls/ one would let a client in with no certificate
            plain = [e for e in self.listen if not e.startswith("tls/")]
            if plain:
                raise BusError(f"a process with --tls-dir listens on tls/ endpoints only, got {', '.join(plain)}")
            if self.auth is not None and self.auth.users_file is not None:
                raise BusError("--tls-dir with a listener and --auth-users: choose one way to admit clients")
        if self.tls is not None and self.connect and not any(e.startswith("tls/") for e in self.connect):
            # the certificate would never be presented: a TLS router has no tcp/ port to reach
            raise BusError(f"--tls-dir presents its certificate over tls/ endpoints only, got --connect "
                           f"{', '.join(self.connect)} (ZENOH_CONNECT=tls/HOST:PORT)")


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    """Build the zenoh configuration for ``cfg`` (the one place that knows zenoh's config keys).

    Raises BusError when the base file cannot be read or the auth files are wrong.
    """
    zc = _base_config(cfg.base_config)

    def put(key: str, value: object) -> None:
        try:
            zc.insert_json5(key, json.dumps(value))
        except Exception as exc:  # zenoh.ZError: a value the base file's schema rejects
            raise BusError(f"zenoh config {key}: {str(exc).split(' at /')[0]}") from None

    put("mode", cfg.mode)
    if cfg.connect or not cfg.base_config:
        put("connect/endpoints", cfg.connect)
    if cfg.listen or not cfg.base_config:
        put("listen/endpoints", cfg.listen)
    put("scouting/multicast/enabled", cfg.multicast)
    put("transport/shared_memory/enabled", bool(cfg.shared_memory))
    put("connect/retry", FAST_RETRY)
    # a reconnect to a vanished container address otherwise waits out the 10 s default, and closing
    # the session waits for it (a compose stop then overruns its grace period)
    put("transport/unicast/open_timeout", 1000)
    if cfg.mode == "peer":
        # a star: connecting peers must not mesh with each other through gossip
        put("scouting/gossip/enabled", False)
    if cfg.lowlatency:
        put("transport/unicast/lowlatency", True)
        put("transport/unicast/qos/enabled", False)
    if cfg.lease_ms is not None:
        put("transport/link/tx/lease", int(cfg.lease_ms))
    if cfg.auth is not None:
        try:
            settings = cfg.auth.zenoh_settings()
        except AuthError as exc:
            raise BusError(str(exc)) from None
        for key, value in settings.items():
            put(key, value)
    if cfg.tls is not None:
        try:
            settings = cfg.tls.zenoh_settings(listens=bool(cfg.listen))
        except AuthError as exc:
            raise BusError(str(exc)) from None
        for key, value in settings.items():
            put(key, value)
    return zc


def _base_config(path: str | None) -> zenoh.Config:
    if not path:
        return zenoh.Config()
    if not os.path.isfile(path):
        raise BusError(f"cannot read the zenoh config {path}: no such file")
    try:
        return zenoh.Config.from_file(path)
    except Exception as exc:  # zenoh.ZError: JSON5 syntax or schema
        raise BusError(f"zenoh config {path}: {str(exc).split(' at /')[0]}") from None


_log_initialised = False


def _init_zenoh_log() -> None:
    global _log_initialised
    if not _log_initialised:
        try:
            zenoh.init_log_from_env_or("error")
        except Exception:  # already initialised by someone else
            pass
        _log_initialised = True


def _explain(exc: Exception, cfg: BusConfig) -> str:
    text = str(exc).split(" at /")[0].strip()
    if "Address already in use" in text or "Can not create a new TCP listener" in text:
        return f"cannot listen on {', '.join(cfg.listen)}: address already in use"
    if "Unable to connect" in text:
        who = cfg.auth.credential if cfg.auth is not None else None
        refused = f" (or it refused the credentials of {who.user})" if who is not None else ""
        if cfg.tls is not None:
            refused += f" (or it refused the certificate {cfg.tls.cert})"
        return f"no zenoh router answers at {', '.join(cfg.connect) or 'the configured endpoints'}{refused}"
    return f"zenoh: {text}"


def open_session(cfg: BusConfig, wait_s: float = 20.0) -> zenoh.Session:
    """Open a zenoh session; a client retries until its router answers or ``wait_s`` passes.

    Raises
    ------
    BusError
        One-line reason: port in use, no router within ``wait_s``, malformed configuration.
    """
    _init_zenoh_log()
    zc = zenoh_config(cfg)
    deadline = time.monotonic() + max(0.0, wait_s)
    delay = 0.05
    while True:
        try:
            return zenoh.open(zc)
        except Exception as exc:  # zenoh.ZError, but be safe
            message = _explain(exc, cfg)
            retryable = cfg.mode == "client" and "no zenoh router" in message
            if not retryable or time.monotonic() + delay > deadline:
                raise BusError(message) from None
            log.info("%s; retrying in %.2f s", message, delay)
            time.sleep(delay)
            delay = min(delay * 2, 0.5)
            zc = zenoh_config(cfg)


def add_bus_arguments(parser: argparse.ArgumentParser, default_mode: str = "client") -> None:
    """Add the bus flags every process shares (with ``ZENOH_CONNECT`` / ``ZENOH_LISTEN`` fallbacks)."""
    g = parser.add_argument_group("bus (zenoh)")
    g.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable, comma-separated; "
                        "default $ZENOH_CONNECT)")
    g.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                   help="zenoh endpoint to listen on (repeatable; default $ZENOH_LISTEN or none)")
    g.add_argument("--mode", choices=MODES, default=os.environ.get("ZENOH_MODE", default_mode),
                   help=f"zenoh mode (default {default_mode}; 'router' hosts a router in this process)")
    g.add_argument("--multicast-scouting", action="store_true", help="enable zenoh multicast scouting (off by default)")
    g.add_argument("--lowlatency", action="store_true", help="zenoh lowlatency transport (all nodes must agree)")
    g.add_argument("--lease-ms", type=int, default=None, help="zenoh transport lease in ms (presence timeout)")
    g.add_argument("--shared-memory", action="store_true",
                   help="zenoh's shared-memory transport (off unless asked for)")
    g.add_argument("--connect-wait", type=float, default=float(os.environ.get("FK_CONNECT_WAIT", "30")),
                   metavar="SECONDS", help="how long a client retries to reach its router (default 30)")
    add_auth_arguments(g)


def add_auth_arguments(g) -> None:
    """``--bus-config``, ``--auth-file``, ``--auth-users``, ``--insecure-bus`` (also for ``freekick router``)."""
    g.add_argument("--bus-config", default=None, metavar="FILE",
                   help="zenoh config file (JSON5) as the base; the project's settings win (default $ZENOH_CONFIG)")
    g.add_argument("--auth-file", default=None, metavar="FILE",
                   help="this process's bus credentials, JSON {user, password} (default $FK_AUTH_FILE)")
    g.add_argument("--auth-users", default=None, metavar="FILE",
                   help="accept only these users (user:password lines) and enforce the run's ACL "
                        "(default $FK_AUTH_USERS)")
    g.add_argument("--tls-dir", default=None, metavar="DIR",
                   help="this process's mutual-TLS bundle from python -m common.tls (ca.pem, cert.pem, key.pem, and "
                        "clients.txt, whom it admits when it listens) (default $FK_TLS_DIR)")
    g.add_argument("--insecure-bus", action="store_true",
                   help="use the bus without credentials, even if FK_AUTH_FILE/FK_AUTH_USERS/FK_TLS_DIR are set "
                        "(also FK_INSECURE_BUS=1)")


def bus_auth_from_args(ns: argparse.Namespace, peer_acl: bool = False) -> BusAuth | None:
    """The :class:`BusAuth` of parsed :func:`add_auth_arguments` flags (None: an open bus)."""
    auth_file, users = getattr(ns, "auth_file", None), getattr(ns, "auth_users", None)
    if insecure_from_args(ns):
        if auth_file or users:
            raise BusError("--insecure-bus (or FK_INSECURE_BUS=1) contradicts --auth-file/--auth-users")
        return None
    auth_file = auth_file or os.environ.get("FK_AUTH_FILE") or None
    users = users or os.environ.get("FK_AUTH_USERS") or None
    # like its router, a process's credentials may come up after it (compose: the router writes them)
    deadline = time.monotonic() + max(0.0, float(getattr(ns, "connect_wait", 0) or 0))
    while any(p and not os.path.exists(p) for p in (auth_file, users)) and time.monotonic() < deadline:
        time.sleep(0.2)
    try:
        return load_bus_auth(auth_file, users, peer_acl)
    except AuthError as exc:
        raise BusError(str(exc)) from None


def bus_tls_from_args(ns: argparse.Namespace, peer_acl: bool = False) -> BusTls | None:
    """The :class:`BusTls` of ``--tls-dir`` (or ``FK_TLS_DIR``); None without one or with ``--insecure-bus``."""
    tls_dir = getattr(ns, "tls_dir", None)
    if insecure_from_args(ns):
        if tls_dir:
            raise BusError("--insecure-bus (or FK_INSECURE_BUS=1) contradicts --tls-dir")
        return None
    try:
        return load_bus_tls(tls_dir or os.environ.get("FK_TLS_DIR") or None, peer_acl)
    except AuthError as exc:
        raise BusError(str(exc)) from None


def insecure_from_args(ns: argparse.Namespace) -> bool:
    """``--insecure-bus`` or ``FK_INSECURE_BUS=1``: an open bus, asked for explicitly."""
    return bool(getattr(ns, "insecure_bus", False)) or os.environ.get("FK_INSECURE_BUS", "") == "1"


def base_config_from_args(ns: argparse.Namespace) -> str | None:
    return getattr(ns, "bus_config", None) or os.environ.get("ZENOH_CONFIG") or None


def bus_config_from_args(ns: argparse.Namespace) -> BusConfig:
    """The :class:`BusConfig` for parsed :func:`add_bus_arguments` flags; raises BusError when invalid."""
    connect = ns.connect if ns.connect else _env_list("ZENOH_CONNECT")
    listen = ns.listen if ns.listen else _env_list("ZENOH_LISTEN")
    # a peer that listens and also connects out cannot name the peer it connected to (common.auth)
    peer_acl = ns.mode == "peer" and bool(connect)
    return BusConfig(mode=ns.mode, connect=connect, listen=listen, multicast=ns.multicast_scouting,
                     lowlatency=getattr(ns, "lowlatency", False), lease_ms=getattr(ns, "lease_ms", None),
                     base_config=base_config_from_args(ns), auth=bus_auth_from_args(ns, peer_acl),
                     shared_memory=getattr(ns, "shared_memory", False), tls=bus_tls_from_args(ns, peer_acl))


def _env_list(name: str) -> list[str]:
    value = os.environ.get(name, "").strip()
    return [value] if value else []


def declare_token(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """Declare this process's liveliness token (it vanishes when the process or its session dies).

    Keep the returned object alive: a token that is garbage-collected is undeclared at once.
    """
    return session.liveliness().declare_token(key)


class PresenceWatcher:
    """Tracks which liveliness tokens under ``keyexpr`` are alive.

    ``on_change(key, alive)`` is called from zenoh's thread for every appearance or
    disappearance.  ``wait_for`` blocks (bounded) until a token is alive.
    """

    def __init__(self, session: zenoh.Session, keyexpr: str,
                 on_change: Callable[[str, bool], None] | None = None) -> None:
        self._alive: set[str] = set()
        self._cond = threading.Condition()
        self._on_change = on_change
        self._sub = session.liveliness().declare_subscriber(keyexpr, self._sample, history=True)

    def _sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._cond:
            if alive:
                self._alive.add(key)
            else:
                self._alive.discard(key)
            self._cond.notify_all()
        if self._on_change is not None:
            try:
                self._on_change(key, alive)
            except Exception:  # a callback bug must not kill zenoh's thread
                log.exception("presence callback failed")

    @property
    def alive(self) -> set[str]:
        with self._cond:
            return set(self._alive)

    def is_alive(self, key: str) -> bool:
        with self._cond:
            return key in self._alive

    def wait_for(self, key: str, timeout: float, present: bool = True) -> bool:
        """Wait until ``key`` is alive (or gone, with ``present=False``); False on timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while (key in self._alive) != present:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:
            pass


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def close_quietly(session: zenoh.Session | None) -> None:
    """Close a session, swallowing errors (processes must exit: REFERENCE-zenoh.md pitfall 1)."""
    if session is not None:
        try:
            session.close()
        except Exception:
            pass


def undeclare_all(entities) -> None:
    """Undeclare zenoh entities (subscribers, queryables, tokens, publishers), swallowing errors.

    Callback subscribers and queryables keep a non-daemon thread alive until undeclared
    (REFERENCE-zenoh.md pitfall 1), so every process undeclares what it declared before exiting.
    """
    for e in entities:
        try:
            e.undeclare()
        except Exception:
            pass
