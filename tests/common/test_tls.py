"""Mutual TLS per role (common.tls) against a real router on loopback (``python -m common.router --tls-dir``).

As with usrpwd (test_auth.py), denials are silent, so each is checked by reception: a put that must
be dropped is followed by one on the sender's own key, and the subscriber sees the second and not the first.
"""

from __future__ import annotations

import stat
import threading
import time
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from common.auth import RUN_ROLES, AuthError, BusAuth, CredentialStore, load_credential, username
from common.bus import BusConfig, BusError, close_quietly, free_tcp_port, open_session
from common.keys import Keys
from common.tls import CLIENTS, BusTls, TlsStore, load_bus_tls
from tests.conftest import wait_ready

RUN = "tls1"
KEYS = Keys(RUN)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> TlsStore:
    return TlsStore.create(tmp_path_factory.mktemp("pki") / "tls", {RUN: RUN_ROLES}, ["router.example"])


@pytest.fixture
def tls_router(spawn, store) -> str:
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    wait_ready(spawn("-m", "common.router", "--listen", endpoint, "--tls-dir", str(store.router_dir)))
    return endpoint


def session_as(store: TlsStore, endpoint: str, role: str, wait_s: float = 5.0):
    return open_session(BusConfig(connect=[endpoint], tls=load_bus_tls(store.tls_dir(RUN, role))), wait_s=wait_s)


class Inbox:
    def __init__(self, session) -> None:
        self.keys: list[str] = []
        self._cond = threading.Condition()
        self._sub = session.declare_subscriber(f"{KEYS.root}/**", self._put)

    def _put(self, sample) -> None:
        with self._cond:
            self.keys.append(str(sample.key_expr))
            self._cond.notify_all()

    def wait_for(self, key: str, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while key not in self.keys:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self) -> None:
        self._sub.undeclare()


def _cn(path: Path) -> str:
    cert = x509.load_pem_x509_certificate(path.read_bytes())
    return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


def test_store_has_one_private_bundle_per_role_named_like_the_usrpwd_users(store):
    assert stat.S_IMODE(store.root.stat().st_mode) == 0o700
    for role in RUN_ROLES:
        d = store.tls_dir(RUN, role)
        assert _cn(d / "cert.pem") == username(RUN, role)
        assert not (d / CLIENTS).exists() and not (d / "ca.key").exists()
    router = x509.load_pem_x509_certificate((store.router_dir / "cert.pem").read_bytes())
    san = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    assert san.get_values_for_type(x509.DNSName) == ["router.example"]
    assert (store.router_dir / CLIENTS).read_text().split() == sorted(username(RUN, r) for r in RUN_ROLES)
    for path in store.root.rglob("*"):
        assert stat.S_IMODE(path.stat().st_mode) == (0o700 if path.is_dir() else 0o600), path


def test_mtls_router_admits_each_role_on_its_own_keys_only(store, tls_router):
    watcher = session_as(store, tls_router, "server")
    l1 = session_as(store, tls_router, "l1")
    l2 = session_as(store, tls_router, "l2")
    inbox = Inbox(watcher)
    try:
        time.sleep(0.3)   # let the subscription reach the router
        l1.put(KEYS.cmd("l1"), b"own")
        assert inbox.wait_for(KEYS.cmd("l1")), "l1's put on its own cmd never arrived"
        n = len(inbox.keys)
        l2.put(KEYS.cmd("l1"), b"forged")
        l2.put(KEYS.trainer_cmd, b"forged")
        l2.put(KEYS.cmd("l2"), b"own")       # sent after the forged ones on the same link
        assert inbox.wait_for(KEYS.cmd("l2"))
        assert inbox.keys[n:] == [KEYS.cmd("l2")], inbox.keys[n:]
    finally:
        inbox.close()
        for s in (watcher, l1, l2):
            close_quietly(s)


def test_clients_without_a_valid_certificate_are_refused(store, tls_router, tmp_path):
    ca_only = tmp_path / "ca-only.json5"
    ca_only.write_text('{ transport: { link: { tls: { root_ca_certificate: "%s" } } } }'
                       % (store.router_dir / "ca.pem"))
    rogue = TlsStore.create(tmp_path / "rogue", {RUN: ["l1"]})
    # the same CA the router trusts for the server's name, but a client certificate from another CA
    forged = BusTls(ca=store.tls_dir(RUN, "l1") / "ca.pem", cert=rogue.tls_dir(RUN, "l1") / "cert.pem",
                    key=rogue.tls_dir(RUN, "l1") / "key.pem")
    tcp = "tcp/" + tls_router.removeprefix("tls/")
    for cfg in (BusConfig(connect=[tls_router], base_config=str(ca_only)),   # no client certificate
                BusConfig(connect=[tls_router], tls=forged),                  # signed by another CA
                BusConfig(connect=[tcp])):                                    # plain tcp to the tls port
        t0 = time.monotonic()
        with pytest.raises(BusError, match="no zenoh router answers"):
            close_quietly(open_session(cfg, wait_s=1.0))
        assert time.monotonic() - t0 < 10


def test_bad_inputs_are_one_line_auth_errors(tmp_path):
    for runs, hosts, match in (({"r" * 60: ["trainer"]}, [], "longer than the 64"),
                               ({"r": ["admin"]}, [], "unknown role"),
                               ({"r": ["l1"]}, ["bad host"], "bad host")):
        with pytest.raises(AuthError, match=match):
            TlsStore.create(tmp_path / "s", runs, hosts)
    assert not (tmp_path / "s").exists()
    (tmp_path / "b").mkdir()
    with pytest.raises(AuthError, match="no CA certificate"):
        load_bus_tls(tmp_path / "b")
    with pytest.raises(AuthError, match="no such directory"):
        load_bus_tls(tmp_path / "nowhere")


def test_router_bundle_refuses_a_plain_listener_and_usrpwd_mix(store, tmp_path):
    router = load_bus_tls(store.router_dir)
    assert router.listens and router.clients == tuple(sorted(username(RUN, r) for r in RUN_ROLES))
    with pytest.raises(BusError, match="tls/ endpoints only"):
        BusConfig(mode="router", listen=["tls/127.0.0.1:7000", "tcp/127.0.0.1:7001"], tls=router)
    users = CredentialStore.create(tmp_path / "auth", {RUN: ["l1"]})
    auth = BusAuth(load_credential(users.auth_file(RUN, "l1")), users.users_file)
    with pytest.raises(BusError, match="choose one"):
        BusConfig(mode="router", listen=["tls/127.0.0.1:7000"], tls=router, auth=auth)
    settings = router.zenoh_settings()
    assert settings["transport/link/tls"]["enable_mtls"] is True
    subjects = settings["access_control"]["subjects"]
    assert {"id": f"{RUN}.l1", "cert_common_names": [f"{RUN}.l1"]} in subjects
    assert not any("usernames" in s for s in subjects)


def test_train_tls_gives_each_process_its_own_bundle_and_no_password(tmp_path):
    from services.run_config import ConfigError
    from services.study.launcher import TrainingConfig, commands, run_certificates, run_credentials

    for topology, server_dir in (("embedded", "router"), ("router", f"{RUN}.server")):
        cfg = TrainingConfig(out=tmp_path / topology, topology=topology, run_id=RUN, tls=True)
        tls = run_certificates(cfg)
        assert run_credentials(cfg) is None
        cmds = commands(cfg, "tls/127.0.0.1:7447", tls=tls)
        dirs = {name: Path(cmd[cmd.index("--tls-dir") + 1]).name for name, cmd in cmds.items()}
        assert dirs == {"server": server_dir, "trainer": f"{RUN}.trainer", "kicker": f"{RUN}.l1",
                        "receiver": f"{RUN}.l2", "defender": f"{RUN}.r2", "goalie": f"{RUN}.r1"}, topology
        assert not any("--auth-file" in cmd or "--auth-users" in cmd for cmd in cmds.values())
    for bad in ({"topology": "peer"}, {"connect": "tls/127.0.0.1:7447"}, {"insecure_bus": True}):
        with pytest.raises(ConfigError, match="--tls needs"):
            TrainingConfig(out=tmp_path / "bad", tls=True, **bad)


def test_freekick_train_tls_completes_a_short_run(tmp_path):
    import json
    import subprocess
    import sys

    from tests.conftest import REPO, child_env

    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "services.cli", "train", "--tls", "--episodes", "5", "--out", str(out)],
                       cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=90,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["episodes"] == 5
    assert (out / "tls" / "router" / CLIENTS).is_file() and not (out / "auth").exists()


def test_a_client_bundle_refuses_a_plain_connect(store):
    with pytest.raises(BusError, match="over tls/ endpoints only, got --connect tcp/127.0.0.1:7447"):
        BusConfig(connect=["tcp/127.0.0.1:7447"], tls=load_bus_tls(store.tls_dir(RUN, "l1")))


def test_peer_mode_listener_with_the_router_bundle_admits_peers_by_certificate(store):
    """zenoh's peer mode on tls/: a peer listening with the router bundle (as the sim server of the peer
    topology listens) links to a peer with a role's certificate and enforces the ACL on it; a peer with
    no certificate gets no link.  What ``freekick train --tls --topology peer`` still lacks is a listening
    trainer: a role's bundle cannot listen (zenoh: "Missing TLS private key"; its certificate is a client's)."""
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    server = open_session(BusConfig(mode="peer", listen=[endpoint], tls=load_bus_tls(store.router_dir)))
    inbox = Inbox(server)
    peers = []
    try:
        l2 = open_session(BusConfig(mode="peer", connect=[endpoint], tls=load_bus_tls(store.tls_dir(RUN, "l2"))),
                          wait_s=5.0)
        peers.append(l2)
        time.sleep(0.3)
        l2.put(KEYS.cmd("l1"), b"forged")
        l2.put(KEYS.trainer_cmd, b"forged")
        l2.put(KEYS.cmd("l2"), b"own")
        assert inbox.wait_for(KEYS.cmd("l2"))
        assert inbox.keys == [KEYS.cmd("l2")], inbox.keys
        peers.append(open_session(BusConfig(mode="peer", connect=[endpoint]), wait_s=1.0))   # no certificate
        time.sleep(1.0)
        assert [str(z) for z in server.info.peers_zid()] == [str(l2.info.zid())]
        listening_trainer = BusConfig(mode="peer", connect=[endpoint], listen=[f"tls/127.0.0.1:{free_tcp_port()}"],
                                      tls=load_bus_tls(store.tls_dir(RUN, "trainer")))
        with pytest.raises(BusError, match="Missing TLS private key"):
            peers.append(open_session(listening_trainer, wait_s=2.0))
    finally:
        inbox.close()
        for s in (*peers, server):
            close_quietly(s)
