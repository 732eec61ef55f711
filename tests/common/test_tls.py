"""Mutual TLS per role (common.tls) against a real router on loopback (``python -m common.router --tls-dir``).

As with usrpwd (test_auth.py), denials are silent, so each is checked by reception: a put that must
be dropped is followed by one on the sender's own key, and the subscriber sees the second and not the first.
"""

from __future__ import annotations

import stat
import time
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.auth import RUN_ROLES, AuthError, BusAuth, CredentialStore, load_credential, username
from common.bus import BusConfig, BusError, close_quietly, free_tcp_port, open_session
from common.keys import Keys
from common.tls import CLIENTS, BusTls, TlsStore, load_bus_tls
from tests.common.inbox import Inbox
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


def _cn(path: Path) -> str:
    cert = x509.load_pem_x509_certificate(path.read_bytes())
    return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


def test_store_has_one_private_bundle_per_role_named_like_the_usrpwd_users(store):
    assert stat.S_IMODE(store.root.stat().st_mode) == 0o700
    users = sorted(username(RUN, r) for r in RUN_ROLES)
    for name, cn in (("router", "freekick-router"), *((u, u) for u in users)):
        d = store.root / name
        cert = x509.load_pem_x509_certificate((d / "cert.pem").read_bytes())
        assert _cn(d / "cert.pem") == cn
        assert not (d / "ca.key").exists()
        assert (d / CLIENTS).read_text().split() == users
        # good for both ends of a link: a role's process may listen as a peer
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert set(eku) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}, name
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"], name
        assert san.get_values_for_type(x509.DNSName) == ["router.example"], name
    for path in store.root.rglob("*"):
        assert stat.S_IMODE(path.stat().st_mode) == (0o700 if path.is_dir() else 0o600), path


def test_mtls_router_admits_each_role_on_its_own_keys_only(store, tls_router):
    watcher = session_as(store, tls_router, "server")
    l1 = session_as(store, tls_router, "l1")
    l2 = session_as(store, tls_router, "l2")
    inbox = Inbox(watcher, RUN)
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


def test_a_listener_refuses_a_plain_endpoint_and_usrpwd_mix(store, tmp_path):
    router = load_bus_tls(store.router_dir)
    assert router.clients == tuple(sorted(username(RUN, r) for r in RUN_ROLES))
    for bundle in (router, load_bus_tls(store.tls_dir(RUN, "server"))):
        with pytest.raises(BusError, match="tls/ endpoints only"):
            BusConfig(mode="router", listen=["tls/127.0.0.1:7000", "tcp/127.0.0.1:7001"], tls=bundle)
    users = CredentialStore.create(tmp_path / "auth", {RUN: ["l1"]})
    auth = BusAuth(load_credential(users.auth_file(RUN, "l1")), users.users_file)
    with pytest.raises(BusError, match="choose one"):
        BusConfig(mode="router", listen=["tls/127.0.0.1:7000"], tls=router, auth=auth)
    settings = router.zenoh_settings(listens=True)
    assert settings["transport/link/tls"]["enable_mtls"] is True
    assert settings["transport/link/tls"]["listen_private_key"] == str(router.key)
    acl = settings["access_control"]
    assert acl["default_permission"] == "deny"
    assert {"id": f"{RUN}.l1", "cert_common_names": [f"{RUN}.l1"]} in acl["subjects"]
    assert not any("usernames" in s for s in acl["subjects"])
    # a process that only connects enforces nothing and needs no listen key
    connecting = load_bus_tls(store.tls_dir(RUN, "l1")).zenoh_settings()
    assert "access_control" not in connecting and "listen_private_key" not in connecting["transport/link/tls"]
    # the peer topology's trainer: the peer rules (default allow), by certificate name
    peer = load_bus_tls(store.tls_dir(RUN, "trainer"), peer_acl=True).zenoh_settings(listens=True)["access_control"]
    assert peer["default_permission"] == "allow"
    assert {"id": f"{RUN}.l2", "cert_common_names": [f"{RUN}.l2"]} in peer["subjects"]
    # a bundle made without clients.txt cannot listen: one line naming it
    (tmp_path / "old").mkdir()
    for name in ("ca.pem", "cert.pem", "key.pem"):
        (tmp_path / "old" / name).write_bytes((store.tls_dir(RUN, "l1") / name).read_bytes())
    with pytest.raises(BusError, match="no clients.txt"):
        open_session(BusConfig(mode="peer", listen=[f"tls/127.0.0.1:{free_tcp_port()}"],
                               tls=load_bus_tls(tmp_path / "old")), wait_s=0)


def test_train_tls_gives_each_process_its_own_bundle_and_no_password(tmp_path):
    from services.run_config import ConfigError
    from services.study.launcher import TrainingConfig, commands, run_certificates, run_credentials

    for topology, server_dir in (("embedded", "router"), ("router", f"{RUN}.server"), ("peer", f"{RUN}.server")):
        cfg = TrainingConfig(out=tmp_path / topology, topology=topology, run_id=RUN, tls=True)
        tls = run_certificates(cfg)
        assert run_credentials(cfg) is None
        cmds = commands(cfg, "tls/127.0.0.1:7447", tls=tls)
        dirs = {name: Path(cmd[cmd.index("--tls-dir") + 1]).name for name, cmd in cmds.items()}
        assert dirs == {"server": server_dir, "trainer": f"{RUN}.trainer", "kicker": f"{RUN}.l1",
                        "receiver": f"{RUN}.l2", "defender": f"{RUN}.r2", "goalie": f"{RUN}.r1"}, topology
        assert not any("--auth-file" in cmd or "--auth-users" in cmd for cmd in cmds.values())
    t, k = cmds["trainer"], cmds["kicker"]   # peer: the trainer listens on tls/ too, the learners link to it
    trainer_ep = t[t.index("--listen") + 1]
    assert trainer_ep.startswith("tls/127.0.0.1:") and trainer_ep in k
    for bad in ({"connect": "tls/127.0.0.1:7447"}, {"insecure_bus": True}, {"auth_dir": tmp_path}):
        with pytest.raises(ConfigError, match="--tls hosts the run's own bus"):
            TrainingConfig(out=tmp_path / "bad", tls=True, **bad)


def _train(out: Path, *flags: str) -> None:
    import json
    import subprocess
    import sys

    from tests.conftest import REPO, child_env

    r = subprocess.run([sys.executable, "-m", "services.cli", "train", *flags, "--progress", "0", "--out", str(out)],
                       cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=90,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"], summary


def test_freekick_train_tls_completes_a_short_run(tmp_path):
    out = tmp_path / "run"
    _train(out, "--tls", "--episodes", "5")
    assert (out / "tls" / "router" / CLIENTS).is_file() and not (out / "auth").exists()


def test_freekick_train_tls_peer_topology_logs_what_the_usrpwd_peer_run_logs(tmp_path):
    """The peer topology on mutual TLS (the server and the trainer listen with their own role's
    certificate) plays the same game as on usrpwd: the same episodes.csv, byte for byte."""
    _train(tmp_path / "tls", "--tls", "--topology", "peer", "--episodes", "6", "--seed", "3")
    _train(tmp_path / "usrpwd", "--topology", "peer", "--episodes", "6", "--seed", "3")
    assert not (tmp_path / "tls" / "auth").exists() and (tmp_path / "usrpwd" / "auth" / "users.txt").is_file()
    tls_rows = (tmp_path / "tls" / "episodes.csv").read_bytes()
    assert len(tls_rows.splitlines()) == 7
    assert tls_rows == (tmp_path / "usrpwd" / "episodes.csv").read_bytes()


def test_a_client_bundle_refuses_a_plain_connect(store):
    with pytest.raises(BusError, match="over tls/ endpoints only, got --connect tcp/127.0.0.1:7447"):
        BusConfig(connect=["tcp/127.0.0.1:7447"], tls=load_bus_tls(store.tls_dir(RUN, "l1")))


def test_peer_topology_on_tls_admits_each_role_by_its_own_certificate(store):
    """The peer topology on tls/: the server listens with its role's bundle (default-deny ACL by common
    name), the trainer listens with its own and connects to the server (the peer ACL by common name).
    l2's certificate putting on other roles' keys is delivered to neither; its own cmd and report are,
    and so is the server's look at the trainer.  A peer with no certificate gets no link to either."""
    server_ep, trainer_ep = (f"tls/127.0.0.1:{free_tcp_port()}" for _ in range(2))
    server = open_session(BusConfig(mode="peer", listen=[server_ep], tls=load_bus_tls(store.tls_dir(RUN, "server"))),
                          wait_s=0)
    trainer = open_session(BusConfig(mode="peer", listen=[trainer_ep], connect=[server_ep],
                                     tls=load_bus_tls(store.tls_dir(RUN, "trainer"), peer_acl=True)), wait_s=0)
    at_server, at_trainer = Inbox(server, RUN), Inbox(trainer, RUN)
    peers = []
    try:
        l2 = open_session(BusConfig(mode="peer", connect=[server_ep, trainer_ep],
                                    tls=load_bus_tls(store.tls_dir(RUN, "l2"))), wait_s=0)
        peers.append(l2)
        peers.append(open_session(BusConfig(mode="peer", connect=[server_ep, trainer_ep]), wait_s=0))  # no certificate
        deadline = time.monotonic() + 5
        while len(list(trainer.info.peers_zid())) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)   # let the subscriptions cross the links
        server.put(KEYS.look, b"real")
        assert at_trainer.wait_for(KEYS.look), "the server's look never reached the trainer"
        n_server, n_trainer = len(at_server.keys), len(at_trainer.keys)
        peers[1].put(KEYS.cmd("l2"), b"anonymous")
        for key in (KEYS.cmd("l1"), KEYS.report("l1"), KEYS.trainer_cmd, KEYS.look, KEYS.sense("l1")):
            l2.put(key, b"forged")
        l2.put(KEYS.cmd("l2"), b"own")       # sent after the forged ones on the same links
        l2.put(KEYS.report("l2"), b"own")
        assert at_server.wait_for(KEYS.report("l2")) and at_trainer.wait_for(KEYS.report("l2"))
        time.sleep(0.2)
        assert at_server.keys[n_server:] == [KEYS.cmd("l2"), KEYS.report("l2")], at_server.keys[n_server:]
        assert at_trainer.keys[n_trainer:] == [KEYS.cmd("l2"), KEYS.report("l2")], at_trainer.keys[n_trainer:]
        l2_zid = str(l2.info.zid())
        assert sorted(str(z) for z in server.info.peers_zid()) == sorted([str(trainer.info.zid()), l2_zid])
        assert sorted(str(z) for z in trainer.info.peers_zid()) == sorted([str(server.info.zid()), l2_zid])
    finally:
        at_server.close()
        at_trainer.close()
        for s in (*peers, trainer, server):
            close_quietly(s)
