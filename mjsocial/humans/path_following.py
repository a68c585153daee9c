"""Walking along a polyline path: the geometry a person's tour needs every control step, compiled.

A path is a (M, 2) float64 array of corners in the MuJoCo world frame (x, y, metres); a person at
``position`` heads for ``path[corner]``, then the corners after it, and stops at ``path[-1]``.
``corner == len(path)`` means the path is walked to its end. The functions are numba-compiled (they run
for every person at every control step, and for every step of the look-ahead the rewards use); with
``NUMBA_DISABLE_JIT=1`` they run as plain Python with the same results.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True)


@_jit
def walk(position: np.ndarray, path: np.ndarray, corner: int, distance: float):
    """The point ``distance`` m along ``position -> path[corner] -> ... -> path[-1]``, and the index of the
    next corner after it (``len(path)`` once at the end, where it stops)."""
    here_x, here_y = position[0], position[1]
    while corner < len(path):
        length = math.hypot(here_x - path[corner, 0], here_y - path[corner, 1])
        if length > distance:
            f = distance / length
            point = np.array([here_x + (path[corner, 0] - here_x) * f, here_y + (path[corner, 1] - here_y) * f])
            return point, corner
        distance -= length
        here_x, here_y = path[corner, 0], path[corner, 1]
        corner += 1
    return np.array([path[-1, 0], path[-1, 1]]), corner


@_jit
def advance(position: np.ndarray, path: np.ndarray, corner: int, tolerance: float) -> int:
    """The next corner to head for from ``position``: corners within ``tolerance`` m are passed, and
    ``len(path)`` (arrived) once the path's end is within ``tolerance``."""
    x, y = position[0], position[1]
    while corner < len(path) - 1 and math.hypot(x - path[corner, 0], y - path[corner, 1]) <= tolerance:
        corner += 1
    if corner == len(path) or math.hypot(x - path[-1, 0], y - path[-1, 1]) <= tolerance:
        return len(path)
    return corner


@_jit
def remaining_length(position: np.ndarray, path: np.ndarray, corner: int) -> float:
    """Length in m of ``position -> path[corner] -> ... -> path[-1]``."""
    total, x, y = 0.0, position[0], position[1]
    for k in range(corner, len(path)):
        total += math.hypot(path[k, 0] - x, path[k, 1] - y)
        x, y = path[k, 0], path[k, 1]
    return total


@_jit
def walk_ahead(position: np.ndarray, path: np.ndarray, corner: int, pause_left: float, step: float,
               tolerance: float, dt: float, out: np.ndarray, start: int):
    """Fill ``out[start:]`` ((H, 2), m) with where a person walking ``path`` (``step`` m per control step
    of ``dt`` s, standing first for ``pause_left`` s) is after each control step, with no one to avoid.

    Stops early at the step on which it reaches the path's end. Returns ``(k, position, pause_left)``:
    the first row not filled (``len(out)`` if all were), where it is then and what is left of its pause.
    """
    for k in range(start, len(out)):
        if pause_left > 0:
            pause_left -= dt
        else:
            position, corner = walk(position, path, corner, step)
            corner = advance(position, path, corner, tolerance)
        out[k, 0], out[k, 1] = position[0], position[1]
        if corner == len(path):
            return k + 1, position, pause_left
    return len(out), position, pause_left


# --- Everyone at once: paths packed as corners (sum M_i, 2) with person i's at offsets[i]:offsets[i + 1] ---

ARRIVED, STUCK = 1, 2  # `follow_all` events


def pack(paths) -> tuple[np.ndarray, np.ndarray]:
    """``(corners, offsets)``: the (M_i, 2) paths one after another, and (N + 1,) where each starts."""
    offsets = np.zeros(len(paths) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(p) for p in paths])
    corners = np.concatenate(paths) if len(paths) else np.zeros((0, 2))
    return np.ascontiguousarray(corners, dtype=np.float64), offsets


@_jit
def walk_all(positions, corners, offsets, corner, steps, walking):
    """`walk` for every walking person (``steps`` m each); others stay. Returns (targets (N, 2), corner
    after each target (N,))."""
    targets, corner_after = positions.copy(), corner.copy()
    for i in range(len(positions)):
        if walking[i]:
            target, c = walk(positions[i], corners[offsets[i]:offsets[i + 1]], corner[i], steps[i])
            targets[i, 0], targets[i, 1], corner_after[i] = target[0], target[1], c
    return targets, corner_after


@_jit
def follow_all(positions, targets, corner_after, corners, offsets, corner, best_remaining, stalled, walking,
               tolerance, dt, stuck_time):
    """Progress of every walking person along its path after it moved (its step aimed at ``targets``):
    updates ``corner``, ``best_remaining`` (m) and ``stalled`` (s) in place and returns per person 0,
    ``ARRIVED`` (its path's end reached) or ``STUCK`` (its remaining path has not shrunk by ``tolerance``
    for ``stuck_time`` s); the caller starts the next leg or re-plans for those."""
    events = np.zeros(len(positions), dtype=np.int64)
    for i in range(len(positions)):
        if not walking[i]:
            continue
        path, position = corners[offsets[i]:offsets[i + 1]], positions[i]
        if math.hypot(position[0] - targets[i, 0], position[1] - targets[i, 1]) <= tolerance:
            corner[i] = corner_after[i]  # the step went as planned: the corners it rounded are behind
        corner[i] = advance(position, path, corner[i], tolerance)
        if corner[i] == len(path):
            events[i] = ARRIVED
            continue
        remaining = remaining_length(position, path, corner[i])
        if remaining < best_remaining[i] - tolerance:
            best_remaining[i], stalled[i] = remaining, 0.0
            continue
        stalled[i] += dt
        if stalled[i] >= stuck_time:
            events[i] = STUCK
    return events



@_jit
def walk_ahead_all(positions, corners, offsets, corner, pause_left, steps, tolerance, dt, out):
    """`walk_ahead` for everyone from row 0 of ``out`` ((N, H, 2), m); returns per person the first row
    not filled (H unless its path ends within the horizon: the caller goes on along its next leg)."""
    filled = np.empty(len(positions), dtype=np.int64)
    for i in range(len(positions)):
        filled[i], _, _ = walk_ahead(positions[i], corners[offsets[i]:offsets[i + 1]], corner[i], pause_left[i],
                                     steps[i], tolerance, dt, out[i], 0)
    return filled
