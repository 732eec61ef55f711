"""Fixtures of the viewer tests: headless Debian chromium driven by selenium, and viewer processes."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator

import pytest

from tests.conftest import Spawner, wait_ready

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1560,1000")


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() not in ("", "0", "false", "no")


def _missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium (pip install -e '.[dev]')"
    if not (shutil.which("chromium") or shutil.which("chromium-browser")):
        return "chromium (apt-get install chromium chromium-driver)"
    if not shutil.which("chromedriver"):
        return "chromedriver (apt-get install chromium-driver)"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """A headless chromium; skipped when chromium is absent, unless $CI is set (then it must run)."""
    missing = _missing()
    if missing is not None:
        if in_ci():
            pytest.fail(f"CI is set but {missing} is not installed: the browser tests must run under CI")
        pytest.skip(f"the browser tests need {missing}")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium") or shutil.which("chromium-browser")
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="fk-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    driver.set_page_load_timeout(30)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def start_viewer(spawn: Spawner, *args: str, timeout: float = 30.0) -> str:
    """``freekick view ARGS --port 0`` as a process; returns the page's URL."""
    proc = spawn("-m", "services.cli", "view", *args, "--port", "0")
    return wait_ready(proc, "VIEW", timeout=timeout).split()[1]
