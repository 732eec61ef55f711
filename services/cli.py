"""``freekick``: the system's command line, a dispatcher to each part's own ``main(argv)``."""

from __future__ import annotations

import importlib
import sys

from common.runtime import print_error

#: subcommand -> ("module:function", one-line help).  Each target is ``main(argv) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "router": ("common.router:main", "run a zenoh router in this process"),
    "server": ("sim_server.__main__:main", "run the simulation server"),
    "replay": ("sim_server.replay:main", "play back a recorded game log"),
    "train": ("services.study.launcher:train_main", "one training run: router + server + trainer + 4 players"),
    "reproduce": ("services.study.reproduce:main", "the paper's four experiments, figures and claims"),
    "calibrate": ("services.study.calibrate:main", "calibrate the opponents' strength"),
    "replay-check": ("services.study.replay_check:main", "rerun a finished study's trials, compare their rows"),
    "view": ("services.viewer.app:main", "watch a live run or a game log in the browser"),
}


def _usage() -> str:
    lines = ["usage: freekick COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "freekick COMMAND --help shows the flags of a command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print_error("freekick", f"unknown command {name!r} (one of: {', '.join(COMMANDS)})")
        return 2
    module, func = COMMANDS[name][0].split(":")
    try:
        target = getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError) as exc:
        print_error("freekick", f"command {name!r} is not available: {exc}")
        return 2
    rc = target(rest)
    return 0 if rc is None else int(rc)


if __name__ == "__main__":
    sys.exit(main())
