"""Benchmarks: they print JSON and a short table, and are never timed tests."""

from __future__ import annotations

import json
from pathlib import Path


def emit(results: dict, table: str, out: Path | None, filename: str) -> None:
    """Print ``results`` as JSON and ``table``; with ``out``, also write ``out/filename``."""
    text = json.dumps(results, indent=1)
    print(text)
    print(table)
    if out:
        out.mkdir(parents=True, exist_ok=True)
        (out / filename).write_text(text)
