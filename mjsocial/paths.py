"""Where the shipped data lives: the repository's ``assets/`` folder, or its copy inside an installed wheel."""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def assets_dir() -> Path:
    """``$MJSOCIAL_ASSETS`` if set, else ``assets/`` beside the package (a clone or an editable install),
    else ``mjsocial/_assets`` (a wheel). Raises FileNotFoundError naming the places looked at."""
    candidates = ([Path(os.environ["MJSOCIAL_ASSETS"])] if os.environ.get("MJSOCIAL_ASSETS") else []) + [
        _PACKAGE.parent / "assets", _PACKAGE / "_assets"]
    for candidate in candidates:
        if (candidate / "robot").is_dir():
            return candidate
    raise FileNotFoundError("mjsocial's assets (robot MJCF, prebuilt splits) are not at any of: "
                            + ", ".join(str(c) for c in candidates))
