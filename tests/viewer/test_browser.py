"""The viewer in a real browser (headless Debian chromium, selenium): a live run and a game log."""

from __future__ import annotations

import os
import select
import shutil
import time

from common.bus import BusConfig, close_quietly, open_session
from common.keys import Keys
from common.protocol import StatusReply, decode
from tests.conftest import REPO
from tests.sim.small_game import write_game_log
from tests.viewer.conftest import start_viewer

LIVE_WAIT_S = 60.0


def counters(session, run: str, tries: int = 3) -> dict[str, int]:
    """The server's counters (a server/status query, asked again if a reply does not come)."""
    for _ in range(tries):
        for reply in session.get(Keys(run).status, timeout=5.0):
            st = decode(reply.ok.payload.to_bytes(), StatusReply) if reply.ok is not None else None
            if st:
                return st.counters
    raise AssertionError(f"the server of run {run} did not answer its status {tries} times")


def _text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


def _wait(what: str, cond, timeout: float):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"not within {timeout:g} s: {what}")


#: the live test's frames a second: more than the default (1) so that its waits are short; the default is what
#: the --view tests below watch with
LIVE_FPS = 4.0


def test_live_run_ball_moves_and_cycle_advances(browser, spawn, router, tmp_path):
    run = "viewlive"
    url = start_viewer(spawn, "--run", run, "--connect", router, "--fps", str(LIVE_FPS))
    browser.get(url)
    train = spawn("-m", "services.cli", "train", "--connect", router, "--run-id", run, "--episodes", "2000",
                  "--out", str(tmp_path / "run"), "--progress", "0", "--fresh")
    try:
        pitch = browser.find_element("id", "pitch")
        seen: list[tuple[int, str]] = []

        def moving():
            cyc, ball = _text(browser, "cycle"), pitch.get_attribute("data-ball")
            if cyc.isdigit() and ball:
                if not seen or seen[-1] != (int(cyc), ball):
                    seen.append((int(cyc), ball))
            cycles = [c for c, _ in seen]
            return len({b for _, b in seen}) >= 3 and cycles == sorted(cycles) and cycles[-1] - cycles[0] >= 20

        _wait("the cycle counter advancing and the ball moving on the canvas", moving, LIVE_WAIT_S)
        # the learners' panel: an episode with its experiment, and a policy once the first reports are in
        _wait("the episode panel", lambda: _text(browser, "episode").startswith("episode "), LIVE_WAIT_S)
        _wait("the last episode's outcome and chosen cells",
              lambda: "reward" in _text(browser, "outcome") and "?" not in _text(browser, "outcome"), LIVE_WAIT_S)
        _wait("the policies drawn", lambda: _text(browser, "policy-of").startswith("episode "), LIVE_WAIT_S)
        assert train.poll() is None, "the run ended before the checks"
        shot = tmp_path / "live.png"
        assert browser.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
        if os.environ.get("FK_VIEWER_SCREENSHOT"):   # how docs/viewer.png is made
            shutil.copy(shot, REPO / "docs" / "viewer.png")
        # watched by asking: the page's viewer queries the server's recent records and nothing is
        # published per cycle for it (the monitor stream stays off); nobody watching: the questions stop
        session = open_session(BusConfig(connect=[router]))
        try:
            before = counters(session, run)
            _wait("a few cycles", lambda: counters(session, run)["recent_sent"] >= before["recent_sent"] + 5, 20)
            after = counters(session, run)
            assert after["monitor_sent"] == before["monitor_sent"]
            assert _text(browser, "cycle").isdigit() and int(_text(browser, "cycle")) > seen[-1][0]
            last = [None]

            def stopped() -> bool:   # unchanged over more than a frame's period: nobody is asking
                time.sleep(max(0.5, 1.5 / LIVE_FPS))
                now = counters(session, run)["recent_sent"]
                same, last[0] = now == last[0], now
                return same

            # a hidden page (another tab in front) is asked nothing for; shown again, it is
            page = browser.current_window_handle
            browser.switch_to.new_window("tab")
            _wait("the questions stopping while the page is hidden", stopped, 20)
            browser.close()
            browser.switch_to.window(page)
            hidden_at = counters(session, run)["recent_sent"]
            _wait("the questions again once the page is shown",
                  lambda: counters(session, run)["recent_sent"] >= hidden_at + 3, 20)
            browser.get("about:blank")
            last = [None]
            _wait("the questions stopping once the page is left", stopped, 20)
            assert counters(session, run)["monitor_sent"] == before["monitor_sent"]
        finally:
            close_quietly(session)
        assert train.poll() is None
    finally:
        train.terminate()
        train.wait(timeout=30)


def test_replay_controls_seek_step_play(browser, spawn, tmp_path):
    log = write_game_log(tmp_path / "game.fkl", cycles=80)
    url = start_viewer(spawn, str(log))
    browser.get(url)
    _wait("the first frame", lambda: _text(browser, "cycle") == "0", 20)
    box = browser.find_element("id", "seek-cycle")
    box.clear()
    box.send_keys("37")
    browser.find_element("id", "seek-go").click()
    _wait("seek to cycle 37 shows cycle 37", lambda: _text(browser, "cycle") == "37", 10)
    # the canvas draws it at the browser's next animation frame
    _wait("the canvas drawing cycle 37", lambda: browser.find_element("id", "pitch").get_attribute("data-cycle") == "37",
          10)
    browser.find_element("id", "fwd").click()
    _wait("a step on shows cycle 38", lambda: _text(browser, "cycle") == "38", 10)
    browser.find_element("id", "back").click()
    browser.find_element("id", "back").click()
    _wait("two steps back show cycle 36", lambda: _text(browser, "cycle") == "36", 10)
    browser.find_element("id", "play").click()
    _wait("play advances the cycle", lambda: int(_text(browser, "cycle")) >= 40, 10)
    browser.find_element("id", "play").click()   # pause
    time.sleep(0.5)
    paused = _text(browser, "cycle")
    time.sleep(0.6)
    assert _text(browser, "cycle") == paused


def test_a_run_that_never_shows_up_is_said_on_the_page(browser, spawn, router):
    url = start_viewer(spawn, "--run", "nobodyhere", "--connect", router, "--wait", "1")
    browser.get(url)
    status = _wait("the page says the run has not shown up",
                   lambda: (lambda s: s if "has not shown up" in s else None)(_text(browser, "status")), 20)
    assert "nobodyhere" in status
    assert "error" in browser.find_element("id", "status").get_attribute("class")



def _url_on_stderr(proc, marker: str, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    seen = []
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([proc.stderr], [], [], min(left, 0.2))
        if ready:
            line = proc.stderr.readline()
            if marker in line:
                return line.split(marker, 1)[1].split()[0]
            if not line and proc.poll() is not None:
                break
            seen.append(line)
    raise AssertionError(f"no {marker!r} line within {timeout:g} s; stderr: {''.join(seen)[-500:]}")


def _watch_advancing(browser, url: str) -> None:
    browser.get(url)
    first = _wait("a first cycle", lambda: (lambda c: int(c) if c.isdigit() else None)(_text(browser, "cycle")),
                  LIVE_WAIT_S)
    _wait("the cycle counter advancing", lambda: int(_text(browser, "cycle")) > first + 20, LIVE_WAIT_S)


def test_train_view_starts_the_viewer_beside_the_run(browser, spawn, tmp_path):
    train = spawn("-m", "services.cli", "train", "--view", "--run-id", "trainview", "--episodes", "2000",
                  "--out", str(tmp_path / "run"), "--progress", "0")
    try:
        url = _url_on_stderr(train, "watch the run at ")
        assert url.startswith("http://127.0.0.1:")
        _watch_advancing(browser, url)
        assert _text(browser, "run") == "trainview"
    finally:
        train.terminate()
        train.wait(timeout=30)


def test_reproduce_view_follows_the_studys_trials(browser, spawn, tmp_path):
    study = spawn("-m", "services.cli", "reproduce", "--view", "--out", str(tmp_path / "study"), "--experiments", "1",
                  "--trials", "1", "--episodes", "2000", "--jobs", "1", "--no-figures")
    try:
        url = _url_on_stderr(study, "watch the trials at ")
        _watch_advancing(browser, url)
        assert _text(browser, "run").endswith("-e1t0")
    finally:
        study.terminate()
        study.wait(timeout=40)
