"""On-disk cache files that detect their own corruption.

Every file is written to a temporary name and renamed into place, so a crash leaves no half-written entry
under the final name; each carries a sha256 of its payload, so a truncated or edited file is detected on
load (and then rebuilt by the caller) instead of being used.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path

import numpy as np


def default_cache_dir() -> Path:
    """``$MJSOCIAL_CACHE`` or ``~/.cache/mjsocial``."""
    return Path(os.environ.get("MJSOCIAL_CACHE", Path.home() / ".cache" / "mjsocial"))


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def save_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` (npz) with an integrity digest, atomically."""
    buf = io.BytesIO()
    np.savez(buf, __digest__=np.array(_digest(arrays)), **arrays)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_arrays(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays stored at ``path``, or None if it is missing, truncated, damaged or fails its digest."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except Exception:  # noqa: BLE001 -- a damaged zip or .npy header raises many types (NotImplementedError,
        return None    # tokenize.TokenError, SyntaxError, ...); a cache entry that cannot be read is a miss
    digest = arrays.pop("__digest__", None)
    if digest is None or str(digest) != _digest(arrays):
        return None
    return arrays


def save_hulls(path: Path, hulls) -> None:
    verts = [np.asarray(v, np.float64) for v, _ in hulls]
    faces = [np.asarray(f, np.int32) for _, f in hulls]
    save_arrays(path, {
        "vertices": np.concatenate(verts) if verts else np.zeros((0, 3)),
        "faces": np.concatenate(faces) if faces else np.zeros((0, 3), np.int32),
        "vertex_counts": np.array([len(v) for v in verts], np.int64),
        "face_counts": np.array([len(f) for f in faces], np.int64),
    })


def load_hulls(path: Path):
    """The list of (vertices, faces) hulls stored at ``path``, or None if absent or corrupt."""
    a = load_arrays(path)
    if a is None:
        return None
    if len(a["vertex_counts"]) == 0:
        return []
    vsplit = np.cumsum(a["vertex_counts"])[:-1]
    fsplit = np.cumsum(a["face_counts"])[:-1]
    return list(zip(np.split(a["vertices"], vsplit), np.split(a["faces"], fsplit)))


def file_sha256(path: Path) -> str | None:
    """sha256 of a file's bytes, or None if it does not exist."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def save_json(path: Path, obj: dict) -> None:
    body = json.dumps(obj, indent=1, sort_keys=True)
    atomic_write_bytes(Path(path), json.dumps(
        {"sha256": hashlib.sha256(body.encode()).hexdigest(), "content": obj}, indent=1, sort_keys=True).encode())


def load_json(path: Path) -> dict | None:
    """The object stored by `save_json`, or None if missing, unparsable or failing its digest."""
    try:
        wrapper = json.loads(Path(path).read_text())
        obj = wrapper["content"]
        if hashlib.sha256(json.dumps(obj, indent=1, sort_keys=True).encode()).hexdigest() != wrapper["sha256"]:
            return None
        return obj
    except (OSError, ValueError, KeyError, TypeError):
        return None
