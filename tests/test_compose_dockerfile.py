"""The Dockerfile and the CI script, statically: the properties docker-compose.yml relies on."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCKERFILE = REPO / "Dockerfile"
SCRIPT = REPO / ".ci" / "compose-check.sh"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) pairs, continuation lines joined, comments dropped."""
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def test_base_image_is_a_build_argument_defaulting_to_slim_python() -> None:
    ins = instructions()
    assert ins[0] == ("ARG", "BASE=python:3.11-slim")
    froms = [a for i, a in ins if i == "FROM"]
    assert froms and all(f.split()[0] == "${BASE}" for f in froms), froms


def test_runs_as_a_non_root_user() -> None:
    users = [a for i, a in instructions() if i == "USER"]
    assert users and users[-1] not in ("root", "0"), users


def test_command_is_exec_form_and_sigterm_is_the_stop_signal() -> None:
    ins = dict(instructions())          # last occurrence of each
    cmd = json.loads(ins["CMD"])
    assert cmd[:3] == ["python", "-m", "common.router"]
    assert ins.get("STOPSIGNAL", "SIGTERM") == "SIGTERM"
    assert "ENTRYPOINT" not in ins or ins["ENTRYPOINT"].startswith("[")


def test_offline_wheelhouse_stays_in_the_build_context() -> None:
    patterns = [p.strip() for p in (REPO / ".dockerignore").read_text().splitlines()
                if p.strip() and not p.startswith("#")]
    assert ".git" in patterns
    assert "!dist/wheels" in patterns and patterns.index("!dist/wheels") > patterns.index("dist/*")
    assert "README.md" not in patterns and "pyproject.toml" not in patterns   # pip install needs them


def test_ci_script_is_executable_and_parses() -> None:
    assert SCRIPT.stat().st_mode & 0o111, ".ci/run calls it directly: keep the exec bit"
    bash = shutil.which("bash")
    if bash is None:
        pytest.skip("no bash")
    res = subprocess.run([bash, "-n", str(SCRIPT)], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
