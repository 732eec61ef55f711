"""docker-compose.yml runs the contract's process commands, one container per process.

Checks the file's structure (one image, exec-form commands, configuration interpolated from
FK_* / ZENOH_CONNECT with defaults, the episode log on a volume, SIGTERM-friendly settings) and
then runs every service's command on the host with the compose defaults interpolated, against a
router port where nothing listens: each command must get through argument parsing to the bus
(exit 2 with "no zenoh router ..."), which catches a compose command drifting from its CLI.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COMPOSE = REPO / "docker-compose.yml"

yaml = pytest.importorskip("ruamel.yaml", reason="ruamel.yaml comes with check-jsonschema (dev extra)")

#: service -> (module, required "--flag value" pairs), as in the service table of docs/deployment.md
CONTRACT = {
    "router": ("common.router", {}),
    "server": ("sim_server", {}),
    "trainer": ("services.trainer", {}),
    "kicker": ("services.players.kicker", {"--side": "l", "--unum": "1"}),
    "receiver": ("services.players.receiver", {"--side": "l", "--unum": "2"}),
    "defender": ("services.players.defender", {"--side": "r", "--unum": "2"}),
    "goalie": ("services.players.goalie", {"--side": "r", "--unum": "1"}),
}
_VAR = re.compile(r"\$\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?::-(?P<default>[^}]*))?\}")


def load(path: Path = COMPOSE) -> dict:
    return yaml.YAML(typ="safe", pure=True).load(path.read_text())


def interpolate(value: str, env: dict[str, str]) -> str:
    """Compose's ``${VAR:-default}`` / ``${VAR}`` interpolation (the subset the files use)."""
    def sub(m: re.Match) -> str:
        v = env.get(m.group("name"))
        if v is None or (v == "" and m.group("default") is not None):
            return m.group("default") or ""
        return v
    return _VAR.sub(sub, value)


def flags(cmd: list[str]) -> dict[str, str]:
    return {a: b for a, b in zip(cmd, cmd[1:], strict=False) if a.startswith("--") and not b.startswith("--")}


@pytest.fixture(scope="module")
def compose() -> dict:
    return load()


def test_one_service_per_process(compose: dict) -> None:
    assert set(compose["services"]) == set(CONTRACT)


def test_one_image_built_once(compose: dict) -> None:
    services = compose["services"]
    images = {s["image"] for s in services.values()}
    assert len(images) == 1, f"every service must run the one project image, got {images}"
    built = [name for name, s in services.items() if "build" in s]
    assert built == ["server"], "exactly one service builds the image (the router may be swapped for zenohd)"
    build = services["server"]["build"]
    assert (REPO / build["context"] / build.get("dockerfile", "Dockerfile")).is_file()
    assert "BASE" in build["args"]


@pytest.mark.parametrize("name", sorted(CONTRACT))
def test_service_command_is_the_contract_command(compose: dict, name: str) -> None:
    svc = compose["services"][name]
    cmd = svc["command"]
    assert isinstance(cmd, list) and all(isinstance(a, str) for a in cmd), "exec form: a list of strings"
    module, required = CONTRACT[name]
    assert cmd[:3] == ["python", "-m", module]
    got = flags(cmd)
    for flag, value in required.items():
        assert got.get(flag) == value, f"{name}: {flag} {value} expected, got {got.get(flag)}"
    if name != "router":
        assert got["--run"] == "${FK_RUN:-run1}"
        assert got["--connect"] == "${ZENOH_CONNECT:-tcp/router:7447}"
    else:
        assert got["--listen"] == "tcp/0.0.0.0:7447"


def test_stop_is_quick_and_clean(compose: dict) -> None:
    for name, svc in compose["services"].items():
        assert svc.get("init") is True, f"{name}: init: true (PID 1 forwards SIGTERM)"
        grace = svc.get("stop_grace_period", "10s")
        m = re.fullmatch(r"(\d+)s", grace)
        assert m and int(m.group(1)) < 10, f"{name}: stop_grace_period {grace} is not under 10 s"
        assert svc["environment"]["ZENOH_CONNECT"] == "${ZENOH_CONNECT:-tcp/router:7447}"
        assert "depends_on" not in svc, "services retry the router themselves; depends_on would pull it into subsets"


def test_training_configuration_comes_from_the_environment(compose: dict) -> None:
    cmd = compose["services"]["trainer"]["command"]
    got = flags(cmd)
    assert got["--experiment"] == "${FK_EXPERIMENT:-1}"
    assert got["--episodes"] == "${FK_EPISODES:-20}"
    assert got["--seed"] == "${FK_SEED:-1}"
    assert got["--trial"] == "${FK_TRIAL:-0}"
    assert got["--out"] == "/data/${FK_RUN:-run1}"
    env = {"FK_EPISODES": "7", "FK_RUN": "exp2"}
    assert interpolate(got["--episodes"], env) == "7"
    assert interpolate(got["--out"], env) == "/data/exp2"
    assert interpolate(got["--out"], {}) == "/data/run1"


def test_episode_log_is_on_a_volume(compose: dict) -> None:
    vols = compose["services"]["trainer"]["volumes"]
    assert "${FK_DATA:-episodes}:/data" in vols
    assert "episodes" in compose["volumes"]


def test_zenohd_override_only_swaps_the_router() -> None:
    over = load(REPO / "docker-compose.zenohd.yml")
    assert set(over["services"]) == {"router"}
    router = over["services"]["router"]
    assert router["image"].startswith("${FK_ZENOHD_IMAGE:-eclipse/zenoh:")
    assert "tcp/0.0.0.0:7447" in router["command"]


def _runnable(module: str) -> bool:
    """Whether ``python -m module`` has something to run (a module, or a package's __main__)."""
    spec = importlib.util.find_spec(module)
    if spec is None:
        return False
    if spec.submodule_search_locations is not None:
        return importlib.util.find_spec(module + ".__main__") is not None
    return True


def _env_for_commands(tmp_path: Path, port: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FK_", "ZENOH_"))}
    env["ZENOH_CONNECT"] = f"tcp/127.0.0.1:{port}"
    env["FK_CONNECT_WAIT"] = "0"
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.mark.parametrize("name", sorted(n for n in CONTRACT if n != "router"))
def test_service_command_parses_and_reaches_the_bus(compose: dict, name: str, tmp_path: Path) -> None:
    module = CONTRACT[name][0]
    assert _runnable(module), f"python -m {module} is not runnable"
    from common.bus import free_tcp_port

    env = _env_for_commands(tmp_path, free_tcp_port())
    cmd = [interpolate(a, env) for a in compose["services"][name]["command"]]
    if "--out" in cmd:                       # never write /data on the host
        cmd[cmd.index("--out") + 1] = str(tmp_path / "out")
    cmd[0] = sys.executable
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env, cwd=tmp_path)
    out = res.stdout + res.stderr
    assert "usage:" not in out and "unrecognized arguments" not in out, f"{name}: compose command rejected:\n{out}"
    assert res.returncode == 2 and "no zenoh router" in out, (
        f"{name}: expected exit 2 'no zenoh router ...' with no router up, got {res.returncode}:\n{out}")


def test_router_command_parses(compose: dict) -> None:
    cmd = compose["services"]["router"]["command"]
    res = subprocess.run([sys.executable, *cmd[1:], "--help"], capture_output=True, text=True, timeout=60,
                         cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert "--listen" in res.stdout
