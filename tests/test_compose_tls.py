"""docker-compose.tls.yml: the compose run on mutual TLS per role, checked without containers.

The structure (an init service that writes the store with ``python -m common.tls create``, the router
on tls/ with the router bundle only, every other service its own role's bundle and no password),
then the merged services run on the host: the ``certs`` command writes the store, the router and the
six processes start with the merged commands and environments (``/tls`` and ``/data`` moved under a
temporary directory, the router on a free loopback port), and the trainer logs every episode.
``.ci/compose-check.sh tls`` runs the same in containers.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import wait_ready
from tests.test_compose_services import COMPOSE, REPO, interpolate, load

TLS = REPO / "docker-compose.tls.yml"
ROLES = {"server": "server", "trainer": "trainer", "kicker": "l1", "receiver": "l2", "defender": "r2", "goalie": "r1"}
EPISODES = 5


def merged(base: dict, over: dict) -> dict[str, dict]:
    """Each service's command and environment as compose merges the override onto the base file."""
    services = {}
    for name in {*base["services"], *over["services"]}:
        b, o = base["services"].get(name, {}), over["services"].get(name, {})
        services[name] = {"command": o.get("command", b.get("command")),
                          "environment": {**b.get("environment", {}), **o.get("environment", {})},
                          "depends_on": o.get("depends_on", b.get("depends_on"))}
    return services


@pytest.fixture(scope="module")
def services() -> dict[str, dict]:
    return merged(load(COMPOSE), load(TLS))


def test_every_role_presents_its_own_certificate_and_no_password(services):
    for name, role in ROLES.items():
        env = services[name]["environment"]
        assert env["FK_TLS_DIR"] == f"/tls/${{FK_RUN:-run1}}.{role}", name
        assert env["FK_AUTH_FILE"] == "", f"{name}: the usrpwd file must be switched off"
        assert services[name]["depends_on"] == {"certs": {"condition": "service_completed_successfully"}}, name
    router = services["router"]
    assert router["command"] == ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447",
                                 "--tls-dir", "/tls/router"]
    assert router["environment"]["FK_AUTH_USERS"] == ""
    certs = " ".join(services["certs"]["command"])
    assert "python -m common.tls create --dir /tls --run ${FK_RUN:-run1} --host router," in certs


def _host(arg: str, tmp: Path) -> str:
    return arg.replace("/tls", str(tmp / "tls")).replace("/data/", str(tmp / "data") + "/")


def test_the_merged_services_run_on_tls(services, tmp_path):
    from common.bus import free_tcp_port

    port = free_tcp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FK_", "ZENOH_"))}
    env.update(FK_RUN="ct", FK_EPISODES=str(EPISODES), ZENOH_CONNECT=f"tls/127.0.0.1:{port}",
               PYTHONPATH=str(REPO) + os.pathsep + env.get("PYTHONPATH", ""), PYTHONUNBUFFERED="1")
    (tmp_path / "tls").mkdir()

    def argv(name: str) -> list[str]:
        cmd = [_host(interpolate(a, env), tmp_path) for a in services[name]["command"]]
        return [a.replace("tls/0.0.0.0:7447", f"tls/127.0.0.1:{port}") for a in cmd]

    def env_of(name: str) -> dict[str, str]:
        own = {k: _host(interpolate(str(v), env), tmp_path) for k, v in services[name]["environment"].items()}
        own.pop("ZENOH_CONNECT", None)   # the host's endpoint, not the container network's default
        return {**env, **own}

    certs = argv("certs")
    certs[-1] = certs[-1].replace("python -m", f"{sys.executable} -m")
    for _ in range(2):   # the second run keeps the store (the marker)
        subprocess.run(certs, env=env_of("certs"), check=True, timeout=60, cwd=tmp_path, capture_output=True)
    assert sorted(p.name for p in (tmp_path / "tls").iterdir()) == sorted(
        [".created-ct", "ca.key", "ca.pem", "router", *(f"ct.{r}" for r in ROLES.values())])
    procs = []
    try:
        for name in ("router", "server", "trainer", "kicker", "receiver", "defender", "goalie"):
            cmd = argv(name)
            cmd[0] = sys.executable
            procs.append(subprocess.Popen(cmd, env=env_of(name), cwd=tmp_path, text=True, stdin=subprocess.DEVNULL,
                                          stdout=subprocess.PIPE if name == "router" else subprocess.DEVNULL,
                                          stderr=subprocess.PIPE if name == "trainer" else subprocess.DEVNULL))
            if name == "router":
                wait_ready(procs[0])
        trainer = procs[2]
        _, err = trainer.communicate(timeout=120)
        assert trainer.returncode == 0, err[-2000:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    with open(tmp_path / "data" / "ct" / "episodes.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == EPISODES
