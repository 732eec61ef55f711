"""Reading a run's episode log in tests."""

from __future__ import annotations

import csv
from pathlib import Path


def rows(out: Path) -> list[dict]:
    """The rows of ``out/episodes.csv`` ([] while the file does not exist yet)."""
    try:
        with open(out / "episodes.csv", newline="") as fh:
            return list(csv.DictReader(fh))
    except FileNotFoundError:
        return []
