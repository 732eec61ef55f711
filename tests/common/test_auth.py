"""Authentication and access control of the bus (common.auth), against a real router on loopback.

ACL denials are silent (``put`` returns normally), so every denial is checked by reception: a
subscriber that is allowed to receive sees the forged message or not, and a control message sent
after it on the same link proves the subscriber would have seen it.
"""

from __future__ import annotations

import json
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from common.auth import (
    RUN_ROLES,
    AuthError,
    BusAuth,
    CredentialStore,
    acl_for,
    load_credential,
    parse_username,
    read_users,
)
from common.bus import BusConfig, BusError, close_quietly, free_tcp_port, open_session
from common.keys import Keys
from tests.common.inbox import Inbox
from tests.conftest import wait_ready

RUN, OTHER = "acl1", "acl2"
KEYS = Keys(RUN)


@pytest.fixture
def store(tmp_path) -> CredentialStore:
    return CredentialStore.create(tmp_path / "auth", {RUN: (*RUN_ROLES, "observer", "uplink"),
                                                      OTHER: ("l2",)})


@pytest.fixture
def secured_router(spawn, store) -> str:
    """``python -m common.router --auth-users users.txt`` on a free loopback port."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    wait_ready(spawn("-m", "common.router", "--listen", endpoint, "--auth-users", str(store.users_file)))
    return endpoint


def session_as(store: CredentialStore, endpoint: str, role: str, run: str = RUN, mode: str = "client"):
    """A session connected to ``endpoint`` as ``run``'s ``role``."""
    cred = load_credential(store.auth_file(run, role))
    return open_session(BusConfig(mode=mode, connect=[endpoint], auth=BusAuth(credential=cred)), wait_s=5.0)


def test_store_files_are_private_and_name_each_role(store):
    assert stat.S_IMODE(store.root.stat().st_mode) == 0o700
    files = sorted(p.name for p in store.root.iterdir())
    assert "users.txt" in files and f"{RUN}.l1.json" in files and f"{RUN}.server.json" in files
    for p in store.root.iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o600, p
    users = read_users(store.users_file)
    cred = load_credential(store.auth_file(RUN, "l1"))
    assert users[cred.user] == cred.password and cred.user == f"{RUN}.l1"
    assert len(set(users.values())) == len(users)          # one password per user
    assert cred.password not in repr(cred)


def test_acl_is_default_deny_and_grants_each_role_its_own_keys():
    acl = acl_for([f"{RUN}.{r}" for r in RUN_ROLES])
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    # one deny: the server's cmd subscriber is made known to the senders of cmds only
    assert [r["id"] for r in acl["rules"] if r["permission"] != "allow"] == [f"{RUN}:no-cmd-subscriber"]
    policies = {p["id"]: p["rules"] for p in acl["policies"]}
    assert f"{RUN}:no-cmd-subscriber" in policies["everyone"]
    assert [u for u, ids in policies.items() if f"{RUN}:cmd-subscriber" in ids] == \
        sorted(f"{RUN}.{r}" for r in RUN_ROLES if r not in ("server", "observer"))

    def puts(role):
        return rules[f"{RUN}.{role}:put"]["key_exprs"]

    # each role puts on its own keys of both transports, one game's and the batch of --games
    assert puts("l1") == [KEYS.cmd("l1"), KEYS.report("l1"), KEYS.batch_cmd("l1"), KEYS.batch_report("l1")]
    assert puts("trainer") == [KEYS.trainer_cmd, KEYS.batch_trainer_cmd]
    assert set(puts("server")) == {KEYS.sense("*"), KEYS.error("*"), KEYS.look, KEYS.monitor,
                                   KEYS.batch_sense("*"), KEYS.batch_error("*"), KEYS.batch_look}
    assert rules[f"{RUN}.l2:liveliness_token"]["key_exprs"] == [KEYS.alive("l2")]
    assert rules[f"{RUN}.server:reply"]["key_exprs"] == [KEYS.init, KEYS.status, KEYS.recent]
    # everyone of the run may receive within the run, send nothing outside it; outside the run it may only
    # find the runs whose trainer is there (read-only)
    outside = [r for r in acl["rules"] if not all(e.startswith(f"fk/{RUN}/") for e in r["key_exprs"])]
    assert [(r["id"], r["key_exprs"]) for r in outside] == [("discover:trainers", ["fk/*/alive/trainer"])]
    assert set(outside[0]["messages"]) == {"declare_liveliness_subscriber", "liveliness_query"}


@pytest.mark.parametrize("bad", ["noroleatall", "run.l12", "bad run.l1", ".server", "run.admin"])
def test_user_names_must_be_run_dot_role(bad):
    with pytest.raises(AuthError):
        parse_username(bad)


def test_bad_auth_files_are_one_line_errors(tmp_path):
    (tmp_path / "c.json").write_text("{\"user\": \"x\"}")
    (tmp_path / "u.txt").write_text("nocolon\n")
    for path, reader in ((tmp_path / "c.json", load_credential), (tmp_path / "u.txt", read_users),
                         (tmp_path / "missing", load_credential)):
        with pytest.raises(AuthError) as info:
            reader(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)
    r = subprocess.run([sys.executable, "-m", "common.router", "--listen", f"tcp/127.0.0.1:{free_tcp_port()}",
                        "--auth-users", str(tmp_path / "u.txt")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "expected user:password" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "common.router", "--insecure-bus", "--auth-users",
                        str(tmp_path / "u.txt")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "contradicts" in r.stderr


def test_unauthenticated_and_wrong_password_clients_are_refused(secured_router, store, tmp_path):
    with pytest.raises(BusError, match="no zenoh router answers"):
        open_session(BusConfig(connect=[secured_router]), wait_s=0.5)
    cred = load_credential(store.auth_file(RUN, "l1"))
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"user": cred.user, "password": cred.password + "x"}))
    with pytest.raises(BusError, match="refused the credentials"):
        open_session(BusConfig(connect=[secured_router], auth=BusAuth(credential=load_credential(wrong))), wait_s=0.5)


def _only_l2s_own_puts_and_token_arrive(l2, inbox) -> None:
    """l2 forges l1's token and puts on its own cmd keys: only its own puts and token reach ``inbox``
    (whatever l2 or others forged before)."""
    token = l2.liveliness().declare_token(KEYS.alive("l1"))
    own = l2.liveliness().declare_token(KEYS.alive("l2"))
    try:
        l2.put(KEYS.cmd("l2"), b"control")
        l2.put(KEYS.batch_cmd("l2"), b"control")
        assert inbox.wait(lambda b: KEYS.batch_cmd("l2") in b.keys and KEYS.alive("l2") in b.tokens)
        time.sleep(0.3)
        assert inbox.keys == [KEYS.cmd("l2"), KEYS.batch_cmd("l2")] and inbox.tokens == {KEYS.alive("l2")}
    finally:
        token.undeclare()
        own.undeclare()


def test_a_role_cannot_put_on_another_roles_keys_nor_forge_its_token(secured_router, store):
    """l2 (authenticated) forges l1's cmd and report, the trainer's cmd, a sense, a look, an error and
    l1's token; none reaches a subscriber that may receive every key of the run.  Its own cmd does."""
    watcher = session_as(store, secured_router, "server")
    l2 = session_as(store, secured_router, "l2")
    stranger = session_as(store, secured_router, "l2", run=OTHER)     # a user of another run
    inbox = Inbox(watcher, RUN)
    try:
        time.sleep(0.5)   # declarations propagate
        forged = [KEYS.cmd("l1"), KEYS.report("l1"), KEYS.trainer_cmd, KEYS.sense("l1"), KEYS.look,
                  KEYS.error("l1"), KEYS.monitor, KEYS.status, KEYS.batch_cmd("l1"), KEYS.batch_report("l1"),
                  KEYS.batch_trainer_cmd, KEYS.batch_sense("l1"), KEYS.batch_look, KEYS.batch_error("l1")]
        for key in forged:
            l2.put(key, b"forged")
            stranger.put(key, b"forged")
        stranger.put(KEYS.cmd("l2"), b"forged")
        _only_l2s_own_puts_and_token_arrive(l2, inbox)
    finally:
        inbox.close()
        for s in (stranger, l2, watcher):
            close_quietly(s)


def test_each_role_is_delivered_its_own_keys(secured_router, store):
    watcher = session_as(store, secured_router, "observer")
    senders = {role: session_as(store, secured_router, role) for role in ("server", "trainer", "l1", "r2", "observer")}
    inbox = Inbox(watcher, RUN)
    try:
        time.sleep(0.5)
        senders["server"].put(KEYS.sense("l1"), b"s")
        senders["server"].put(KEYS.look, b"s")
        senders["trainer"].put(KEYS.trainer_cmd, b"t")
        senders["l1"].put(KEYS.cmd("l1"), b"c")
        senders["l1"].put(KEYS.report("l1"), b"r")
        senders["r2"].put(KEYS.cmd("r2"), b"c")
        senders["server"].put(KEYS.batch_sense("l1"), b"s")
        senders["server"].put(KEYS.batch_look, b"s")
        senders["trainer"].put(KEYS.batch_trainer_cmd, b"t")
        senders["l1"].put(KEYS.batch_cmd("l1"), b"c")
        senders["l1"].put(KEYS.batch_report("l1"), b"r")
        tokens = [senders["trainer"].liveliness().declare_token(KEYS.alive_trainer),
                  senders["r2"].liveliness().declare_token(KEYS.alive("r2"))]
        want = {KEYS.sense("l1"), KEYS.look, KEYS.trainer_cmd, KEYS.cmd("l1"), KEYS.report("l1"), KEYS.cmd("r2"),
                KEYS.batch_sense("l1"), KEYS.batch_look, KEYS.batch_trainer_cmd, KEYS.batch_cmd("l1"),
                KEYS.batch_report("l1")}
        assert inbox.wait(lambda b: set(b.keys) == want and b.tokens == {KEYS.alive_trainer, KEYS.alive("r2")}), \
            (inbox.keys, inbox.tokens)
        # an observer may send nothing (another session: a session's own puts reach its own subscribers)
        senders["observer"].put(KEYS.cmd("l1"), b"forged")
        senders["l1"].put(KEYS.cmd("l1"), b"control")
        assert inbox.wait(lambda b: b.keys.count(KEYS.cmd("l1")) == 2)
        time.sleep(0.2)
        assert inbox.keys.count(KEYS.cmd("l1")) == 2   # the observer's put went nowhere
        for t in tokens:
            t.undeclare()
    finally:
        inbox.close()
        for s in (*senders.values(), watcher):
            close_quietly(s)


def test_only_the_senders_of_cmds_learn_of_the_servers_cmd_subscriber(secured_router, store):
    """A zenoh publisher that knows no subscriber drops its puts in its own process: the observer's
    flood on the cmd keys never reaches the router (no CPU of the run's spent on it)."""
    server = session_as(store, secured_router, "server")
    heard: list[str] = []
    sub = server.declare_subscriber(KEYS.cmd_every, lambda sample: heard.append(str(sample.key_expr)))
    l1, trainer, observer = (session_as(store, secured_router, r) for r in ("l1", "trainer", "observer"))
    try:
        mine = [l1.declare_publisher(KEYS.cmd("l1")), trainer.declare_publisher(KEYS.trainer_cmd)]
        theirs = [observer.declare_publisher(KEYS.cmd("l1")), observer.declare_publisher(KEYS.trainer_cmd),
                  observer.declare_publisher(KEYS.batch_cmd("l1"))]
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(p.matching_status.matching for p in mine):
            time.sleep(0.05)
        assert all(p.matching_status.matching for p in mine)
        time.sleep(0.3)
        assert not any(p.matching_status.matching for p in theirs)
        for n in range(3000):
            theirs[n % 3].put(b"\xc1")
        mine[0].put(b"c")
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not heard:
            time.sleep(0.02)
        time.sleep(0.2)
        assert heard == [KEYS.cmd("l1")]
        for p in mine + theirs:
            p.undeclare()
    finally:
        sub.undeclare()
        for s in (l1, trainer, observer, server):
            close_quietly(s)


def test_a_listening_peer_enforces_the_acl_on_its_ingress(store):
    """Peer topology: the server listens as a peer with the users file; peers connect to it directly."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    server = open_session(BusConfig(mode="peer", listen=[endpoint], auth=BusAuth(users_file=store.users_file)),
                          wait_s=0)
    inbox = Inbox(server, RUN)
    l2 = session_as(store, endpoint, "l2", mode="peer")
    anonymous = open_session(BusConfig(mode="peer", connect=[endpoint]), wait_s=0)   # a peer opens, unlinked
    try:
        time.sleep(0.5)
        anonymous.put(KEYS.cmd("l2"), b"anonymous")
        anon_token = anonymous.liveliness().declare_token(KEYS.alive("l1"))
        for key in (KEYS.cmd("l1"), KEYS.trainer_cmd, KEYS.look, KEYS.sense("l1")):
            l2.put(key, b"forged")
        _only_l2s_own_puts_and_token_arrive(l2, inbox)
        anon_token.undeclare()
    finally:
        inbox.close()
        for s in (anonymous, l2, server):
            close_quietly(s)


def test_the_peer_trainer_admits_only_a_players_own_messages(store):
    """The trainer of the peer topology listens for the players and connects to the server: its ACL
    (default allow for the server it connected to) denies a player's forged look or another's report."""
    server_ep, trainer_ep = (f"tcp/127.0.0.1:{free_tcp_port()}" for _ in range(2))
    server = open_session(BusConfig(mode="peer", listen=[server_ep], auth=BusAuth(users_file=store.users_file)),
                          wait_s=0)
    trainer = open_session(BusConfig(mode="peer", listen=[trainer_ep], connect=[server_ep],
                                     auth=BusAuth(load_credential(store.auth_file(RUN, "trainer")),
                                                  store.users_file, peer_acl=True)), wait_s=0)
    inbox = Inbox(trainer, RUN)
    l2 = session_as(store, trainer_ep, "l2", mode="peer")
    try:
        time.sleep(0.6)
        server.put(KEYS.look, b"real")                       # the server's link: allowed
        assert inbox.wait(lambda b: KEYS.look in b.keys)
        for key in (KEYS.look, KEYS.report("l1"), KEYS.cmd("l1"), KEYS.trainer_cmd):
            l2.put(key, b"forged")
        token = l2.liveliness().declare_token(KEYS.alive("l1"))
        l2.put(KEYS.report("l2"), b"control")
        assert inbox.wait(lambda b: KEYS.report("l2") in b.keys)
        time.sleep(0.3)
        assert inbox.keys == [KEYS.look, KEYS.report("l2")] and KEYS.alive("l1") not in inbox.tokens
        token.undeclare()
    finally:
        inbox.close()
        for s in (l2, trainer, server):
            close_quietly(s)


def test_a_linked_run_authenticates_to_the_study_router_as_its_uplink(secured_router, store, tmp_path):
    """``freekick train --uplink E --auth-dir D`` (how ``freekick reproduce`` runs a trial): the run's
    router logs in to the study router as ``<run>.uplink``; an observer of the study router reaches
    the run's server there."""
    from common.protocol import StatusReply, decode
    from services.run_config import RunConfig
    from services.study.launcher import TrainingConfig, run_training

    cfg = TrainingConfig(RunConfig(episodes=300), out=tmp_path / "run", run_id=RUN, uplink=secured_router, auth_dir=store.root,
                         progress=0, timeout=90)
    errors: list[BaseException] = []
    t = threading.Thread(target=lambda: _run(run_training, cfg, errors), daemon=True)
    t.start()
    observer = session_as(store, secured_router, "observer")
    try:
        status = None
        deadline = time.monotonic() + 40
        while status is None and time.monotonic() < deadline and t.is_alive():
            for reply in observer.get(KEYS.status, timeout=1.0):
                msg = decode(reply.ok.payload.to_bytes(), StatusReply) if reply.ok is not None else None
                if msg and msg.cycle > 0:
                    status = msg
        assert status is not None and status.run == RUN, errors
    finally:
        close_quietly(observer)
        t.join(120)
    assert not errors


def _run(fn, cfg, errors) -> None:
    try:
        fn(cfg)
    except BaseException as exc:  # reported by the test
        errors.append(exc)


def test_train_keeps_no_secret_on_a_command_line(tmp_path):
    from services.study.launcher import TrainingConfig, commands, run_credentials

    for topology in ("embedded", "router", "peer"):
        cfg = TrainingConfig(out=tmp_path / topology, topology=topology, run_id="cmdline")
        auth = run_credentials(cfg)
        cmds = commands(cfg, "tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448", auth=auth)
        secrets = set(auth.users().values())
        for name, cmd in cmds.items():
            assert not secrets & set(cmd), name
            assert "--auth-file" in cmd or (name == "server" and topology != "router"), (topology, name)
        assert "--auth-users" in cmds["server"] if topology != "router" else "--auth-users" not in cmds["server"]
    assert run_credentials(TrainingConfig(out=tmp_path / "x", insecure_bus=True)) is None
    assert run_credentials(TrainingConfig(out=tmp_path / "y", connect="tcp/127.0.0.1:7447")) is None


def test_a_bus_config_file_is_the_base_and_the_projects_settings_win(tmp_path):
    from common.bus import zenoh_config

    base = tmp_path / "zenoh.json5"
    base.write_text('{ mode: "router", transport: { link: { rx: { max_message_size: 123456 } } },'
                    ' listen: { endpoints: ["tcp/127.0.0.1:1"] } }')
    zc = zenoh_config(BusConfig(mode="client", connect=["tcp/127.0.0.1:2"], base_config=str(base)))
    assert json.loads(zc.get_json("mode")) == "client"
    assert json.loads(zc.get_json("transport/link/rx/max_message_size")) == 123456
    assert json.loads(zc.get_json("listen/endpoints")) == ["tcp/127.0.0.1:1"]   # none given: the file's
    assert json.loads(zc.get_json("connect/endpoints")) == ["tcp/127.0.0.1:2"]
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(BusError, match="zenoh config"):
        zenoh_config(BusConfig(mode="peer", base_config=str(bad)))
    with pytest.raises(BusError, match="no such file"):
        zenoh_config(BusConfig(mode="peer", base_config=str(Path(tmp_path / "none"))))


def test_a_kept_store_keeps_its_passwords_and_adds_the_missing_users(tmp_path):
    (tmp_path / "auth").mkdir()
    (tmp_path / "auth" / "notes.json").write_text("{}")           # not a user's file: left alone
    first = CredentialStore.create(tmp_path / "auth", {"ra": RUN_ROLES}).users()
    kept = CredentialStore.create(tmp_path / "auth", {"ra": RUN_ROLES, "rb": ("l1",)}, keep=True).users()
    assert {u: kept[u] for u in first} == first and "rb.l1" in kept
    fresh = CredentialStore.create(tmp_path / "auth", {"rc": ("server",)}).users()
    assert list(fresh) == ["rc.server"] and not (tmp_path / "auth" / "ra.l1.json").exists()
    assert (tmp_path / "auth" / "notes.json").exists()


def test_the_auth_cli_writes_a_store_and_a_zenohd_config(tmp_path):
    r = subprocess.run([sys.executable, "-m", "common.auth", "create", "--dir", str(tmp_path / "a"), "--run", "x,y",
                        "--zenohd-config", str(tmp_path / "a" / "zenohd.json5"), "--users-path", "/auth/users.txt"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    cfg = json.loads((tmp_path / "a" / "zenohd.json5").read_text())
    assert cfg["transport"]["auth"]["usrpwd"]["dictionary_file"] == "/auth/users.txt"
    assert cfg["access_control"]["default_permission"] == "deny"
    assert len(read_users(tmp_path / "a" / "users.txt")) == 2 * len(RUN_ROLES)
    r = subprocess.run([sys.executable, "-m", "common.auth", "create", "--dir", str(tmp_path / "b"), "--run", "bad run"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "bad run id" in r.stderr and "Traceback" not in r.stderr


def test_a_process_with_a_missing_auth_file_is_one_line_and_exit_2(tmp_path):
    import os

    from tests.conftest import child_env

    cmd = [sys.executable, "-m", "sim_server", "--run", "x", "--connect", f"tcp/127.0.0.1:{free_tcp_port()}",
           "--connect-wait", "0"]
    r = subprocess.run([*cmd, "--auth-file", str(tmp_path / "none.json")], capture_output=True, text=True,
                       timeout=30, env=child_env())
    assert r.returncode == 2 and "cannot read the auth file" in r.stderr and r.stderr.strip().count("\n") == 0
    env = {**child_env(), "FK_INSECURE_BUS": "1", "FK_AUTH_FILE": str(tmp_path / "none.json")}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode == 2 and "no zenoh router answers" in r.stderr   # the env's auth file is ignored
    assert os.environ.get("FK_INSECURE_BUS") is None
