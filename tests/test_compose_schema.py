"""The compose files validate against the Compose Specification's JSON schema, offline.

Uses check-jsonschema's vendored copy of the schema (``--builtin-schema vendor.compose-spec``),
so no network is needed; check-jsonschema comes with the project's ``dev`` extra.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COMPOSE_FILES = sorted(REPO.glob("docker-compose*.yml"))


def _check_jsonschema() -> list[str]:
    try:
        import check_jsonschema  # noqa: F401
    except ImportError:
        exe = shutil.which("check-jsonschema")
        if exe:
            return [exe]
        if os.environ.get("CI"):
            pytest.fail("check-jsonschema is not installed (it is in the dev extra: pip install -e '.[dev]')")
        pytest.skip("check-jsonschema is not installed (pip install -e '.[dev]')")
    return [sys.executable, "-m", "check_jsonschema"]


def test_compose_files_exist() -> None:
    names = {p.name for p in COMPOSE_FILES}
    assert "docker-compose.yml" in names
    assert "docker-compose.zenohd.yml" in names, "the documented eclipse/zenoh router override is missing"


@pytest.mark.parametrize("path", COMPOSE_FILES, ids=lambda p: p.name)
def test_compose_file_matches_compose_spec(path: Path) -> None:
    cmd = [*_check_jsonschema(), "--builtin-schema", "vendor.compose-spec", str(path)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"{path.name} does not match the compose spec:\n{res.stdout}\n{res.stderr}"
