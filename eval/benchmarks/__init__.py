"""Benchmarks: they print their results as JSON on stdout (and nothing else there: ``> x.json`` parses) and a
short table on stderr, and are never timed tests."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def emit(results: dict, table: str, out: Path | None, filename: str) -> None:
    """Print ``results`` as JSON on stdout and ``table`` on stderr; with ``out``, also write ``out/filename``."""
    text = json.dumps(results, indent=1)
    print(text)
    print(table, file=sys.stderr)
    if out:
        out.mkdir(parents=True, exist_ok=True)
        (out / filename).write_text(text)
