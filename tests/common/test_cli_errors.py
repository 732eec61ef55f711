"""The one CLI error path: every console command and every ``python -m`` entry point, run as a real
subprocess with a bad argument, prints exactly one line ``prog: error: message`` on stderr and
exits with code 2 (no usage dump, no traceback).  No bus is needed: arguments are checked first.

All the processes start at once (a session fixture), so the module costs about one interpreter
start-up of wall time per core rather than one per case.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.conftest import REPO, child_env

PACKAGES = ("common", "sim_server", "services", "featsel")
BUS = ["--run", "x", "--connect", "tcp/127.0.0.1:1"]   # never reached: the arguments fail first
ERROR_LINE = re.compile(r"^[\w. /-]+: error: \S.*$")


def _console_scripts() -> dict[str, str]:
    """[project.scripts] of pyproject.toml: name -> "module:function"."""
    with open(REPO / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["project"]["scripts"]


def _script(name: str) -> list[str]:
    """The console script ``name`` as its installed wrapper runs it (import the target, exit with it)."""
    module, func = _console_scripts()[name].split(":")
    return [sys.executable, "-c", f"import sys; from {module} import {func}; sys.exit({func}())"]


def _module(name: str) -> list[str]:
    return [sys.executable, "-m", name]


#: every python -m entry point -> bad-argument cases (the first one an unknown flag, with the
#: command's required arguments where it has some)
MODULES: dict[str, list[list[str]]] = {
    "common": [["--bogus-flag"]],
    "common.router": [["--bogus-flag"], ["--listen"]],
    "common.auth": [["--bogus-flag"], ["create", "--dir", "D"]],
    "common.tls": [["--bogus-flag"], ["create", "--dir", "D"], ["create", "--dir", "D", "--run", "b c"],
                   ["create", "--dir", "D", "--run", "r", "--host", "bad host"],
                   ["create", "--dir", "D", "--run", "r", "--roles", "admin"]],
    "sim_server": [["--bogus-flag"], [*BUS, "--seed", "abc"], [*BUS, "--games", "0"], [*BUS, "--games", "x"],
                   [*BUS, "--games", "2", "--game-seeds", "1"], [*BUS, "--game-seeds", "1,2"]],
    "sim_server.replay": [["log.msgpack", "--bogus-flag"], ["log.msgpack", "--speed", "fast"]],
    "services.cli": [["--bogus-flag"], ["nosuch"]],
    "services.trainer": [["--bogus-flag"], [*BUS, "--experiment", "9"], [*BUS, "--episodes", "0"],
                         [*BUS, "--seed", "-1"], [*BUS, "--games", "0"], [*BUS, "--games", "2", "--game-out", "a"],
                         [*BUS, "--game-run-id", "a"], [*BUS, "--games", "2", "--game-run-id", "a", "--game-run-id", "b c"]],
    "services.trainer.trainer": [["--bogus-flag"]],
    "services.players.kicker": [["--bogus-flag"], [*BUS, "--experiment", "9"], [*BUS, "--trial", "x"],
                                [*BUS, "--games", "0"], [*BUS, "--games", "2", "--state", "f"],
                                [*BUS, "--games", "2", "--game-state", "f"]],
    "services.players.receiver": [["--bogus-flag"], [*BUS, "--experiment", "0"], [*BUS, "--games", "x"]],
    "services.players.defender": [["--bogus-flag"], [*BUS, "--strength", "2"], [*BUS, "--games", "999"]],
    "services.players.goalie": [["--bogus-flag"], [*BUS, "--strength", "-0.5"]],
    "services.players.trilearn_goalie": [["--bogus-flag"], [*BUS, "--catch-probability", "2"]],
    "services.players.trilearn_defender": [["--bogus-flag"], [*BUS, "--dash-power", "abc"],
                                           [*BUS, "--games", "2", "--seed", "x"]],
    "services.study.launcher": [["--bogus-flag"], ["--experiment", "9"]],
    "services.study.reproduce": [["--out", "OUT", "--bogus-flag"], ["--out", "OUT", "--experiments", "9"]],
    "services.study.calibrate": [["--out", "OUT", "--bogus-flag"], ["--out", "OUT", "--goalie-strengths", "1", "2"]],
    "services.study.replay_check": [["OUT", "--bogus-flag"], ["OUT"], ["OUT", "--episodes", "0"]],
    "services.viewer": [["--bogus-flag"], ["--run", "r", "--fps", "100"]],
    "services.viewer.app": [["--bogus-flag"]],
    "services.rl.examples.random_policy": [["--bogus-flag"], ["--level", "high"]],
    "services.rl.examples.paper_learner": [["--bogus-flag"], ["--episodes", "x"]],
    "services.rl.examples.reinforce_cells": [["--bogus-flag"]],
    "featsel.cli": [["--bogus-flag"], ["select"]],
    "featsel.evaluate": [["sweep", "--dataset", "ecoli", "--bogus-flag"], ["sweep"]],
}

#: freekick and featsel subcommands -> bad-argument cases
SUBCOMMANDS: dict[str, dict[str, list[list[str]]]] = {
    "freekick": {
        "router": [["--bogus-flag"]],
        "server": [["--bogus-flag"]],
        "replay": [["log.msgpack", "--bogus-flag"]],
        "train": [["--bogus-flag"], ["--experiment", "9"], ["--defender-strength", "2"], ["--opponents", "x"],
                  ["--opponents", "planner", "--goalie-arg=--dash-power=50"],
                  ["--goalie-strength", "nan"], ["--topology", "mesh"], ["--setup-cycles", "0"], ["--games", "0"],
                  ["--games", "x"], ["--game-out", "a"], ["--games", "2", "--game-out", "a"],
                  ["--games", "2", "--game-run-id", "a", "--game-run-id", "b c"], ["--tls", "--connect", "tls/127.0.0.1:1"]],
        "reproduce": [["--out", "OUT", "--bogus-flag"], ["--out", "OUT", "--experiments", "9"],
                      ["--out", "OUT", "--defender-strength", "2"], ["--out", "OUT", "--trials", "0"],
                      ["--out", "OUT", "--scheduler", "local:0"], ["--out", "OUT", "--scheduler", "local:x"],
                      ["--out", "OUT", "--scheduler", "foo://"], ["--out", "OUT", "--scheduler", "tcp://"],
                      ["--out", "OUT", "--scheduler", "tcp://host:99999"],
                      ["--out", "OUT", "--scheduler", "local:2", "--view"],
                      ["--out", "OUT", "--games", "0"], ["--out", "OUT", "--jobs", "0"],
                      ["--out", "OUT", "--tls", "--insecure-bus"], ["--out", "OUT", "--tls", "--view"],
                      ["--out", "OUT", "--tls", "--listen", "tcp/127.0.0.1:1"],
                      ["--out", "OUT", "--tls", "--bus", "shared"]],
        "calibrate": [["--out", "OUT", "--bogus-flag"], ["--out", "OUT", "--defender-strengths", "2"]],
        "replay-check": [["OUT", "--bogus-flag"], ["OUT", "--jobs", "0"], ["no-such-study"]],
        "view": [["--bogus-flag"], ["no-such-log.msgpack"], ["--run", "r", "--port", "99999"]],
    },
    "featsel": {
        "select": [["sonar", "--keep", "3", "--bogus-flag"], ["sonar", "--keep", "abc"]],
        "evaluate": [["--bogus-flag"], ["--protocol", "matlab"]],
        "sweep": [["--dataset", "ecoli", "--bogus-flag"], ["--dataset", "ecoli", "--thresholds", "abc"]],
    },
}


def _cases() -> list[tuple[str, list[str]]]:
    cases = [(f"python -m {m} {' '.join(a)}", [*_module(m), *a]) for m, runs in MODULES.items() for a in runs]
    for script, subs in SUBCOMMANDS.items():
        cases += [(f"{script} {sub} {' '.join(a)}", [*_script(script), sub, *a])
                  for sub, runs in subs.items() for a in runs]
        cases.append((f"{script} --bogus-flag", [*_script(script), "--bogus-flag"]))
    return cases


#: the freekick command in a Python where dask.distributed cannot be imported (the cluster extra missing)
NO_DASK = [sys.executable, "-c", "import sys; sys.modules['distributed'] = None; from services.cli import main; "
                                 "sys.exit(main())"]
CASES = _cases() + [("freekick reproduce --scheduler local:2 (no dask)",
                     [*NO_DASK, "reproduce", "--out", "OUT", "--scheduler", "local:2"])]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict[str, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("cli") / "study"

    def run(cmd: list[str]) -> subprocess.CompletedProcess:
        cmd = [str(out) if a == "OUT" else a for a in cmd]
        return subprocess.run(cmd, cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=60,
                              stdin=subprocess.DEVNULL)

    with ThreadPoolExecutor(max_workers=8) as pool:
        done = dict(zip([name for name, _ in CASES], pool.map(run, [cmd for _, cmd in CASES]), strict=True))
    assert not out.exists(), "a command with a bad argument wrote its output directory"
    return done


@pytest.mark.parametrize("name", [name for name, _ in CASES])
def test_bad_argument_is_one_error_line_and_exit_2(results, name):
    r = results[name]
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (name, r.returncode, r.stderr)
    assert len(lines) == 1 and ERROR_LINE.match(lines[0]), (name, r.stderr)
    assert "usage:" not in r.stderr + r.stdout and "Traceback" not in r.stderr, (name, r.stderr)


def test_every_entry_point_and_console_script_is_covered():
    """A module of the packages with a ``__main__`` block (or a __main__.py) is in MODULES, and
    every console script is in SUBCOMMANDS: a new entry point cannot skip the error path."""
    found = set()
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            text = path.read_text()
            if path.name == "__main__.py" or '__name__ == "__main__"' in text:
                parts = path.relative_to(REPO).with_suffix("").parts
                found.add(".".join(parts[:-1] if parts[-1] == "__main__" else parts))
    assert found == set(MODULES)
    assert set(_console_scripts()) == set(SUBCOMMANDS)
    from services.cli import COMMANDS

    assert set(COMMANDS) == set(SUBCOMMANDS["freekick"])


def test_one_error_format_for_config_errors_raised_in_code():
    """ConfigError is the UsageError run_cli prints; the message names the flag."""
    from common.runtime import UsageError, run_cli
    from services.run_config import ConfigError, RunConfig

    assert issubclass(ConfigError, UsageError)
    with pytest.raises(ConfigError, match=r"--defender-strength must be a number in \[0, 1\], got 1.5"):
        RunConfig(defender_strength=1.5)
    with pytest.raises(ConfigError, match="--experiment must be one of 1 2 3 4, got 5"):
        RunConfig(experiment=5)
    assert run_cli("prog", lambda: RunConfig(goalie_strength=-1)) == 2


def test_output_into_a_closed_pipe_ends_quietly_with_141():
    """``command | head``: the reader goes, the command's next write fails with EPIPE; run_cli ends it
    with 141 (a shell's SIGPIPE status) and no traceback."""
    code = ("import sys\nfrom common.runtime import run_cli\n"
            "def main():\n    for i in range(200_000):\n        print('line', i)\n"
            "sys.exit(run_cli('pipe-test', main))\n")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=child_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()                 # the reader goes away while the writer still has 2 MB to write
    _, err = p.communicate(timeout=60)
    assert p.returncode == 141 and b"Traceback" not in err and err == b"", err
