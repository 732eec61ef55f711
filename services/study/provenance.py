"""What a study's rows depend on besides its seeds: the software and the machine that made them.

A seed replays byte for byte with the same Python, numpy and C library on any CPU
(docs/reproduce.md, "Replaying on another machine"), so ``freekick reproduce`` records these in each
``timing.json`` session, and ``freekick replay-check`` compares them with its own when a trial does
not replay: a difference names the likely cause, no difference says the cause is not the platform.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from typing import Any

#: the distributions whose version can change a game's arithmetic or its encoding
PACKAGES = ("numpy", "msgpack", "eclipse-zenoh")


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _numpy_avx512() -> bool | None:
    """Whether numpy dispatches to its AVX-512 paths on this machine (None: not an x86 numpy)."""
    try:
        import numpy as np

        core = getattr(np, "_core", None) or np.core
        feats = core._multiarray_umath.__cpu_features__
    except (ImportError, AttributeError):
        return None
    return bool(feats.get("AVX512F")) if "AVX512F" in feats else None


def platform_record() -> dict[str, Any]:
    """This process's platform, as JSON-able values."""
    libc, libc_version = platform.libc_ver()
    return {"python": platform.python_version(), "implementation": sys.implementation.name,
            **{dist: _version(dist) for dist in PACKAGES},
            "libc": f"{libc} {libc_version}".strip() or "unknown", "machine": platform.machine(),
            "cpu": _cpu_model(), "numpy_avx512": _numpy_avx512()}


#: the entries a replay's bits depend on (the CPU model and numpy's AVX-512 paths no longer do)
REPLAY_KEYS = ("python", "implementation", *PACKAGES, "libc", "machine")


def compare_line(recorded: dict[str, Any] | None, current: dict[str, Any]) -> str:
    """One sentence on the study's platform against this one's, for a trial that did not replay."""
    if not recorded:
        return ("the study records no platform (its timing.json predates the record): compare Python, numpy, "
                "msgpack and the C library by hand")
    differ = [k for k in REPLAY_KEYS if recorded.get(k) != current.get(k)]
    if differ:
        return "the platform differs from the study's: " + "; ".join(
            f"{k} {recorded.get(k)!s} there, {current.get(k)!s} here" for k in differ)
    cpu = "" if recorded.get("cpu") == current.get("cpu") else f" (only the CPU differs: {recorded.get('cpu')} there)"
    return ("the platform is the study's (" + ", ".join(f"{k} {current.get(k)}" for k in ("python", "numpy", "libc"))
            + f"){cpu}: the difference is not the platform's")
