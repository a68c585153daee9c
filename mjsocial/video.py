"""Episode videos: a third-person RGB view, the depth observation and a top-down map, side by side.

    from mjsocial import suite, video
    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0})
    clip = video.record_episode(env, policy, width=320, height=240, path="episode.mp4", fps=8)
    clip.metrics   # the episode's metrics; without a path, clip.frames holds the frames (`write_video`)

One frame per control step (the state after reset, then after every step), ``height`` pixels tall::

    +------------------------+-------------+-------------+
    | RGB, width x height    | depth       | top-down    |
    | (camera behind and     | height x    | map         |
    |  above the robot)      | height      | height x    |
    |                        |             | height      |
    +------------------------+-------------+-------------+
    | policy signals: one bar group per name (optional)  |
    +----------------------------------------------------+

The depth panel is the task's depth observation (black = 0 m, white = ``DEPTH_MAX``), upscaled with
nearest-neighbour sampling; state-observation tasks have none and their frames omit it (their models have no
visual mesh: the RGB view draws the collision hulls instead, `SceneModel.view_option`). The map is drawn
north-up (world +x to the right, +y up) with numpy only: blocked cells dark, the inflation margin (free but
too close to an obstacle for the robot's centre) grey, navigable floor light; the robot's path and disc
(with a heading tick), each person's path and disc in the colour of their capsule, and the goal with its
success-radius circle. The signals strip appears when the policy reports signals (it returns
``(action, {name: scalar or vector})``): each vector element is a bar, coloured like the person of the
same index in the crowd's order (so per-person risk scores match the map; a state-mode policy scoring the
nearest-first rows of ``humans`` reorders them with ``privileged_observation()["human_rows"]``), scalars
in grey.

Text uses a built-in 3x5 bitmap font (digits, capital letters, a few signs); lower case is drawn as upper
case, other characters as ``?``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import secrets
import warnings
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from mjsocial import checks, constants

__all__ = ["EpisodeVideo", "FollowCamera", "MapView", "SignalStrip", "VideoWriter", "check_video_target", "depth_panel",
           "draw_text", "read_video", "record_episode", "text_size", "topdown_map", "write_video"]

# Colours (RGB uint8).
BACKGROUND = (24, 24, 28)
BLOCKED = (64, 64, 70)
MARGIN = (150, 150, 156)
NAVIGABLE = (236, 236, 232)
ROBOT = (30, 30, 30)
ROBOT_TRAIL = (90, 90, 90)
HEADING = (255, 255, 255)
GOAL = (20, 160, 60)
TEXT = (255, 255, 255)
SCALAR_BAR = (170, 170, 170)
OUT_OF_RANGE = (230, 40, 40)

#: Person colours when the caller gives none (the capsule colours of `mjsocial.humans.model`, cycled).
HUMAN_COLOURS = ((204, 84, 66), (61, 120, 184), (92, 158, 84), (217, 166, 51), (140, 92, 168), (77, 168, 173))


# ------------------------------------------------------------------------------------------------------
# Raster helpers. Images are (H, W, 3) uint8; points are pixel coordinates (x to the right, y down),
# the centre of pixel (row r, column c) being (c + 0.5, r + 0.5).

def _fill_disc(image: np.ndarray, centre, radius: float, colour) -> None:
    """Fill the pixels whose centres lie within ``radius`` px of ``centre`` (x, y px)."""
    _fill_where(image, centre, radius + 0.5, colour, lambda d2: d2 <= radius * radius)


def _draw_ring(image: np.ndarray, centre, radius: float, colour, width: float = 1.5) -> None:
    """Draw a circle of ``radius`` px around ``centre`` (x, y px) with a pen ``width`` px wide."""
    half = 0.5 * width
    _fill_where(image, centre, radius + half + 0.5, colour,
                lambda d2: np.abs(np.sqrt(d2) - radius) <= half)


def _fill_where(image: np.ndarray, centre, extent: float, colour, inside: Callable) -> None:
    """Set the pixels within ``extent`` px of ``centre`` for which ``inside(squared distance px²)``."""
    h, w = image.shape[:2]
    cx, cy = float(centre[0]), float(centre[1])
    c0, c1 = max(int(math.floor(cx - extent)), 0), min(int(math.ceil(cx + extent)) + 1, w)
    r0, r1 = max(int(math.floor(cy - extent)), 0), min(int(math.ceil(cy + extent)) + 1, h)
    if c0 >= c1 or r0 >= r1:
        return
    yy, xx = np.mgrid[r0:r1, c0:c1]
    mask = inside((xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2)
    image[r0:r1, c0:c1][mask] = colour


def _draw_polyline(image: np.ndarray, points, colour, width: float = 2.0) -> None:
    """Draw the polyline through (K, 2) pixel points (x, y) with a round pen ``width`` px wide.

    The path is sampled every half pixel and each sample stamps the pen, so the cost grows with the
    path's length in pixels, not with the number of segments.
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(pts) == 0:
        return
    if len(pts) > 1:
        seg = np.diff(pts, axis=0)
        counts = np.maximum(np.ceil(np.linalg.norm(seg, axis=1) / 0.5).astype(int), 1)
        index = np.repeat(np.arange(len(seg)), counts)
        t = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) / np.repeat(counts, counts)
        pts = np.concatenate([pts[index] + t[:, None] * seg[index], pts[-1:]])
    r = max(0.5 * width, 0.5)
    k = int(math.ceil(r))
    dy, dx = np.mgrid[-k:k + 1, -k:k + 1]
    pen = dx**2 + dy**2 <= r * r
    cols = (np.floor(pts[:, 0]).astype(int)[:, None] + dx[pen]).ravel()
    rows = (np.floor(pts[:, 1]).astype(int)[:, None] + dy[pen]).ravel()
    keep = (rows >= 0) & (rows < image.shape[0]) & (cols >= 0) & (cols < image.shape[1])
    image[rows[keep], cols[keep]] = colour


def _fill_rect(image: np.ndarray, x0: int, y0: int, x1: int, y1: int, colour) -> None:
    """Fill columns [x0, x1) and rows [y0, y1) (clipped to the image)."""
    h, w = image.shape[:2]
    image[max(y0, 0):min(y1, h), max(x0, 0):min(x1, w)] = colour


# ------------------------------------------------------------------------------------------------------
# A 3x5 bitmap font: each glyph is five rows of three cells, '#' set.

_GLYPHS = {
    "0": "### #.# #.# #.# ###", "1": ".#. ##. .#. .#. ###", "2": "### ..# ### #.. ###",
    "3": "### ..# .## ..# ###", "4": "#.# #.# ### ..# ..#", "5": "### #.. ### ..# ###",
    "6": "### #.. ### #.# ###", "7": "### ..# .#. .#. .#.", "8": "### #.# ### #.# ###",
    "9": "### #.# ### ..# ###",
    "A": ".#. #.# ### #.# #.#", "B": "##. #.# ##. #.# ##.", "C": ".## #.. #.. #.. .##",
    "D": "##. #.# #.# #.# ##.", "E": "### #.. ##. #.. ###", "F": "### #.. ##. #.. #..",
    "G": ".## #.. #.# #.# .##", "H": "#.# #.# ### #.# #.#", "I": "### .#. .#. .#. ###",
    "J": "..# ..# ..# #.# .#.", "K": "#.# #.# ##. #.# #.#", "L": "#.. #.. #.. #.. ###",
    "M": "#.# ### ### #.# #.#", "N": "##. #.# #.# #.# #.#", "O": ".#. #.# #.# #.# .#.",
    "P": "##. #.# ##. #.. #..", "Q": ".#. #.# #.# ##. .##", "R": "##. #.# ##. #.# #.#",
    "S": ".## #.. .#. ..# ##.", "T": "### .#. .#. .#. .#.", "U": "#.# #.# #.# #.# ###",
    "V": "#.# #.# #.# #.# .#.", "W": "#.# #.# ### ### #.#", "X": "#.# #.# .#. #.# #.#",
    "Y": "#.# #.# .#. .#. .#.", "Z": "### ..# .#. #.. ###",
    " ": "... ... ... ... ...", ".": "... ... ... ... .#.", "-": "... ... ### ... ...",
    "+": "... .#. ### .#. ...", ":": "... .#. ... .#. ...", "/": "..# ..# .#. #.. #..",
    "_": "... ... ... ... ###", "=": "... ### ... ### ...", "?": "### ..# .## ... .#.",
    "(": ".#. #.. #.. #.. .#.", ")": ".#. ..# ..# ..# .#.", "%": "#.# ..# .#. #.. #.#",
}
_GLYPH_MASKS = {ch: np.array([[c == "#" for c in row] for row in rows.split()]) for ch, rows in _GLYPHS.items()}


def text_size(text: str, scale: int = 2) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` drawn by `draw_text` at ``scale``."""
    return (4 * len(text) - 1) * scale if text else 0, 5 * scale


def draw_text(image: np.ndarray, text: str, x: int, y: int, colour=TEXT, scale: int = 2) -> None:
    """Draw ``text`` with its top-left corner at pixel (x, y), each font cell ``scale`` px square."""
    for k, ch in enumerate(text.upper()):
        mask = _GLYPH_MASKS.get(ch, _GLYPH_MASKS["?"])
        big = np.kron(mask, np.ones((scale, scale), bool))
        x0, y0 = x + 4 * scale * k, y
        h, w = image.shape[:2]
        r0, c0 = max(y0, 0), max(x0, 0)
        r1, c1 = min(y0 + big.shape[0], h), min(x0 + big.shape[1], w)
        if r0 < r1 and c0 < c1:
            image[r0:r1, c0:c1][big[r0 - y0:r1 - y0, c0 - x0:c1 - x0]] = colour


def _label(image: np.ndarray, text: str, x: int = 4, y: int = 4, scale: int = 2) -> None:
    """White text on a dark box at (x, y), for panel titles."""
    w, h = text_size(text, scale)
    _fill_rect(image, x - 2, y - 2, x + w + 2, y + h + 2, BACKGROUND)
    draw_text(image, text, x, y, TEXT, scale)


# ------------------------------------------------------------------------------------------------------
# Top-down map

class MapView:
    """The navigability map of one scene fitted into a ``size`` = (width, height) pixel image.

    The map keeps its aspect ratio and is centred; pixels outside it are ``BACKGROUND``. World x runs to the
    right and world y up. The shaded background is computed once; `draw` adds an episode's state on a copy.
    """

    def __init__(self, navmap, size: tuple[int, int]):
        width, height = (int(s) for s in size)
        if width < 1 or height < 1:
            raise ValueError(f"map size must be positive pixels (width, height), got {size!r}")
        self.navmap = navmap
        self.size = (width, height)
        rows, cols = navmap.shape
        extent = np.array([cols, rows], float) * navmap.resolution          # m, (x, y)
        self.pixels_per_metre = float(min(width / extent[0], height / extent[1]))
        # Pixel position of the map's (x min, y max) corner, so the map sits centred.
        self._corner = 0.5 * (np.array([width, height]) - extent * self.pixels_per_metre)
        self.background = self._shade()

    def world_to_pixel(self, xy) -> np.ndarray:
        """(..., 2) world x, y (m) -> (..., 2) pixel x (right), y (down), continuous."""
        xy = np.asarray(xy, float)
        nm = self.navmap
        top = nm.origin[1] + nm.shape[0] * nm.resolution
        px = self._corner[0] + (xy[..., 0] - nm.origin[0]) * self.pixels_per_metre
        py = self._corner[1] + (top - xy[..., 1]) * self.pixels_per_metre
        return np.stack([px, py], axis=-1)

    def _shade(self) -> np.ndarray:
        width, height = self.size
        nm = self.navmap
        image = np.empty((height, width, 3), np.uint8)
        image[:] = BACKGROUND
        # The world point under each pixel centre, then the cell it falls in (nearest-neighbour scaling).
        top = nm.origin[1] + nm.shape[0] * nm.resolution
        x = nm.origin[0] + (np.arange(width) + 0.5 - self._corner[0]) / self.pixels_per_metre
        y = top - (np.arange(height) + 0.5 - self._corner[1]) / self.pixels_per_metre
        col = np.floor((x - nm.origin[0]) / nm.resolution).astype(int)
        row = np.floor((y - nm.origin[1]) / nm.resolution).astype(int)
        col_ok, row_ok = (col >= 0) & (col < nm.shape[1]), (row >= 0) & (row < nm.shape[0])
        rr, cc = np.ix_(np.flatnonzero(row_ok), np.flatnonzero(col_ok))
        cells = (row[row_ok][:, None], col[col_ok][None, :])
        shade = np.where(nm.navigable[cells][..., None], NAVIGABLE,
                         np.where(nm.free[cells][..., None], MARGIN, BLOCKED))
        image[rr, cc] = shade
        return image

    def draw(self, robot_trajectory, human_trajectories=(), goal=None, *, human_colours=None,
             robot_radius: float = constants.ROBOT_RADIUS, human_radius: float = constants.HUMAN_RADIUS,
             success_radius: float | None = None) -> np.ndarray:
        """The map with an episode's state drawn on it: see `topdown_map` for the arguments."""
        image = self.background.copy()
        ppm = self.pixels_per_metre
        line = max(2.0, 0.04 * ppm)       # px, trails are ~4 cm wide (at least two pixels)
        if goal is not None:
            goal_px = self.world_to_pixel(np.asarray(goal, float)[:2])
            if success_radius is not None:
                _draw_ring(image, goal_px, success_radius * ppm, GOAL, width=max(1.0, 0.03 * ppm))
            _fill_disc(image, goal_px, max(2.5, 0.12 * ppm), GOAL)
        colours = HUMAN_COLOURS if human_colours is None else human_colours
        humans = [np.asarray(t, float).reshape(-1, 2) for t in human_trajectories]
        for k, trajectory in enumerate(humans):
            if len(trajectory):
                colour = np.asarray(colours[k % len(colours)], int)
                _draw_polyline(image, self.world_to_pixel(trajectory), (colour + 255) // 2, line)
        robot = np.asarray(robot_trajectory, float)
        robot = robot.reshape(-1, robot.shape[-1]) if robot.size else robot.reshape(0, 2)
        if robot.shape[-1] not in (2, 3):
            raise ValueError(f"robot_trajectory must be (T, 2) x, y or (T, 3) x, y, yaw, got {robot.shape}")
        if len(robot):
            _draw_polyline(image, self.world_to_pixel(robot[:, :2]), ROBOT_TRAIL, line)
        for k, trajectory in enumerate(humans):
            if len(trajectory):
                _fill_disc(image, self.world_to_pixel(trajectory[-1]), human_radius * ppm,
                           colours[k % len(colours)])
        if len(robot):
            centre = self.world_to_pixel(robot[-1, :2])
            radius = robot_radius * ppm
            _fill_disc(image, centre, radius, ROBOT)
            if robot.shape[-1] == 3:
                yaw = robot[-1, 2]
                tip = centre + radius * np.array([math.cos(yaw), -math.sin(yaw)])
                _draw_polyline(image, [centre, tip], HEADING, max(1.0, 0.3 * radius))
        return image


def topdown_map(navmap, robot_trajectory, human_trajectories=(), goal=None, size=(240, 240), *,
                human_colours=None, robot_radius: float = constants.ROBOT_RADIUS,
                human_radius: float = constants.HUMAN_RADIUS, success_radius: float | None = None) -> np.ndarray:
    """A north-up map of one episode's state as a uint8 RGB ``(height, width, 3)`` image.

    Args:
      navmap: the scene's `mjsocial.asset.navmap.NavMap`.
      robot_trajectory: (T, 2) world x, y (m) or (T, 3) x, y, yaw (rad) of the robot so far; the last row
        is its current pose (a disc of ``robot_radius``, with a heading tick when the yaw is given).
      human_trajectories: one (T_k, 2) world x, y array (m) per person, or a (N, T, 2) array; the last row
        is the person's current position (a disc of ``human_radius``).
      goal: world x, y (m) of the goal, or None; drawn as a dot and, with ``success_radius`` (m), a circle.
      size: (width, height) of the image, pixels; the map keeps its aspect ratio and is centred.
      human_colours: RGB per person (cycled); default `HUMAN_COLOURS`. Trails are drawn half-way to white.
      robot_radius, human_radius: disc radii, m.
    """
    return MapView(navmap, size).draw(robot_trajectory, human_trajectories, goal, human_colours=human_colours,
                                      robot_radius=robot_radius, human_radius=human_radius,
                                      success_radius=success_radius)


# ------------------------------------------------------------------------------------------------------
# Panels

@dataclasses.dataclass(frozen=True)
class FollowCamera:
    """A free camera behind and above the robot, turning with it (robot forward = up in the image).

    distance: m from the look-at point; elevation: degrees (< 0 looks down; steep views see over the
    walls of narrow rooms); lookat_height: m above the robot's floor position; cut_height: m above the
    floor where the near clipping plane cuts the view (on its axis), so that a ceiling or the storey above,
    which every scan has, does not hide the room (the camera is above it); None draws everything.

    The default, 4 m at -80°, shows the robot at the start of each of the 45 first episodes of the shipped
    splits; at 5 m and -65° the wall behind a robot starting near one hid it in 6 of them.
    """

    distance: float = 4.0
    elevation: float = -80.0
    lookat_height: float = 0.5
    cut_height: float | None = 2.0

    def near_plane(self) -> float | None:
        """The near clipping distance (m) that cuts the view at ``cut_height``, or None (nothing to cut: no
        cut height, a camera not above it, or a view too shallow for a cut to stay above the robot)."""
        down = math.sin(math.radians(-self.elevation))
        if self.cut_height is None or down < 0.5:
            return None
        near = (self.lookat_height + self.distance * down - self.cut_height) / down
        return near if near > 0 else None

    def place(self, camera, pose, floor_height: float = 0.0) -> None:
        """Aim the ``MjvCamera`` at the robot's pose (x m, y m, yaw rad) on a floor at ``floor_height`` m."""
        camera.lookat[:] = (pose[0], pose[1], floor_height + self.lookat_height)
        camera.distance = self.distance
        camera.azimuth = math.degrees(pose[2])
        camera.elevation = self.elevation


def depth_panel(depth: np.ndarray, size: int) -> np.ndarray:
    """(H, W, 1) or (H, W) depth in [0, 1] -> (size, size·W/H, 3) uint8 grey (black near), nearest-neighbour."""
    d = np.asarray(depth, float).reshape(depth.shape[0], depth.shape[1])
    h, w = d.shape
    out_w = max(1, round(size * w / h))
    rows, cols = (np.arange(size) * h) // size, (np.arange(out_w) * w) // out_w
    grey = np.round(np.clip(d[np.ix_(rows, cols)], 0.0, 1.0) * 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=-1)


def strip_height(panel_height: int) -> int:
    """Pixels of the signals strip below panels ``panel_height`` tall."""
    return max(40, panel_height // 4)


class SignalStrip:
    """Draws a policy's named per-step signals as groups of bars in a ``width x height`` strip.

    names: the signal names, left to right; ranges: name -> (low, high) of the bar scale (default (0, 1)).
    A signal's bars are as wide as its largest size so far allows (a per-person vector may change length
    as people come and go). A value outside its range, infinite ones too, fills its bar to the edge in
    ``OUT_OF_RANGE`` red; a NaN draws no bar; a name missing at a step leaves its group empty. A name not
    in the strip (a signal first reported after the first frame) is not drawn, with a warning once: the
    frame's layout is fixed by then. None of it stops a recording: a policy's signals are its own
    business, and an episode runs the same with a video and without.
    """

    def __init__(self, names: Sequence[str], width: int, height: int, ranges: Mapping | None = None):
        self.names = list(names)
        self.width, self.height = int(width), int(height)
        ranges = dict(ranges or {})
        self.ranges = {}
        for name in self.names:
            low, high = (float(v) for v in ranges.get(name, (0.0, 1.0)))
            if not high > low:
                raise ValueError(f"signal {name!r}: display range must have high > low, got ({low}, {high})")
            self.ranges[name] = (low, high)
        self.sizes: dict[str, int] = {}
        self._warned: set[str] = set()

    def draw(self, signals: Mapping[str, object], step: int) -> np.ndarray:
        image = np.empty((self.height, self.width, 3), np.uint8)
        image[:] = BACKGROUND
        unknown = sorted(set(signals) - set(self.names) - self._warned)
        if unknown:
            warnings.warn(f"step {step}: policy signals {unknown} are not drawn: the signals strip shows "
                          f"{self.names or 'none'}, fixed at the first frame (name them in `signals` to draw "
                          f"them from the start)", stacklevel=2)
            self._warned.update(unknown)
        if not self.names:
            return image
        group = self.width // len(self.names)
        top, bottom = 16, self.height - 4          # px: room for the label above the bars
        for g, name in enumerate(self.names):
            x0 = g * group + 6
            if name not in signals:
                draw_text(image, name, x0, 4)
                continue
            try:
                values = np.asarray(signals[name], float).ravel()
            except (TypeError, ValueError):   # not numbers: name it, draw no bars
                draw_text(image, f"{name} ?", x0, 4)
                continue
            size = self.sizes[name] = max(self.sizes.get(name, 0), values.size)
            if values.size == 0:
                draw_text(image, name, x0, 4)
                continue
            draw_text(image, name if size > 1 else f"{name} {values[0]:.3g}", x0, 4)
            low, high = self.ranges[name]
            span = bottom - top

            def level(v):
                return bottom - int(round((min(max(v, low), high) - low) / (high - low) * span))

            base = level(0.0)
            bar_w = min(max(1, (group - 12) // size - 2), 28)  # px
            for k, v in enumerate(values):
                if math.isnan(v):
                    continue
                colour = SCALAR_BAR if size == 1 else HUMAN_COLOURS[k % len(HUMAN_COLOURS)]
                if not low <= v <= high:
                    colour = OUT_OF_RANGE
                y = level(v)
                bx = x0 + k * (bar_w + 2)
                _fill_rect(image, bx, min(y, base), bx + bar_w, max(y, base) + 1, colour)
            _fill_rect(image, x0, base, x0 + size * (bar_w + 2) - 2, base + 1, TEXT)
        return image


# ------------------------------------------------------------------------------------------------------
# Recording

def _split_policy_output(output):
    """A policy returns an action or (action, signals dict)."""
    if isinstance(output, tuple) and len(output) == 2 and isinstance(output[1], Mapping):
        return output[0], dict(output[1])
    return output, {}


class EpisodeVideo:
    """Composited frames of one episode of a socialnav environment; see the module docstring for the layout.

    Create it after ``env.reset()`` (it reads that episode's scene), call `add` once per timestep, then
    use ``frames``; `close` frees the RGB renderer's GL context. With a ``writer``, each frame goes to it
    instead, and ``frames`` stays empty: memory does not grow with the episode.

    Args:
      env: a socialnav `dm_control.rl.control.Environment`.
      width, height: the RGB panel, pixels; every panel is ``height`` pixels tall.
      camera: ``"follow"`` (a `FollowCamera`), a `FollowCamera`, or the name of a camera in the model
        (``"robot/depth"`` gives the robot's own view in colour). A model camera keeps its vertical field
        of view: the robot's (fovy 90°) sees 90° across only on a square panel (width = height); on the
        default 320 × 240 it sees 106° across, more than the depth panel beside it.
      signals: the names in the signals strip and their display ranges, ``{name: (low, high)}``; with
        None, the names the policy reports at the first step, each on a (0, 1) scale. The strip is
        omitted when there are no names; signals reported later under other names are not drawn (a
        warning says so, once: `SignalStrip`).
      writer: a `VideoWriter` that takes each frame as it is made (the caller closes it), or None to keep
        them in ``frames``.
    """

    def __init__(self, env, width: int = 320, height: int = 240, camera="follow",
                 signals: Mapping[str, tuple[float, float]] | None = None, writer: VideoWriter | None = None):
        from mjsocial.sensors import RgbCamera, free_camera  # GL only where an image is needed

        if width < 1 or height < 1:
            raise ValueError(f"width and height must be positive pixels, got {width}x{height}")
        self.env = env
        self.width, self.height = int(width), int(height)
        task, physics = env.task, env.physics
        self.episode_id = task.episode.episode_id
        self.scene_id = task.episode.scene_id
        model = physics.model.ptr
        if camera == "follow":
            camera = FollowCamera()
        self._follow = camera if isinstance(camera, FollowCamera) else None
        view = free_camera(model) if self._follow is not None else camera
        self._rgb = RgbCamera(model, view, self.width, self.height, scene_option=physics.scene.view_option(),
                              near=self._follow.near_plane() if self._follow is not None else None)
        self._map = MapView(task.source.asset(self.scene_id).navmap, (self.height, self.height))
        self._human_colours = [tuple(int(round(255 * c)) for c in rgba[:3])
                               for rgba in model.geom_rgba[physics.scene.humans.geom_ids]] or None
        self._success_radius = task.protocol.success_distance
        self._signal_ranges = signals
        self._strip: SignalStrip | None = None
        self._robot: list[np.ndarray] = []
        self._humans: list[np.ndarray] = []
        self.frames: list[np.ndarray] = []
        self.num_frames = 0
        self._writer = writer
        self.rewards: list[float] = []
        self._recorder = task.recorder   # this episode's record: the env's next episode gets a new one
        self._final_metrics: dict | None = None

    def add(self, timestep, signals: Mapping[str, object] | None = None) -> np.ndarray:
        """Render the environment's current state (``timestep`` is the one it just returned) as a frame."""
        signals = dict(signals or {})
        task, physics = self.env.task, self.env.physics
        pose = np.array(physics.robot_pose(), float)
        self._robot.append(pose)
        self._humans.append(np.array(task.crowd.positions, float).reshape(-1, 2))
        if timestep.reward is not None:
            self.rewards.append(float(timestep.reward))
        step = self.num_frames
        scale = max(2, self.height // 120)   # font cell, px: titles grow with the panels

        if self._follow is not None:
            self._follow.place(self._rgb.camera, pose, physics.scene.asset.floor_height)
        panels = [self._rgb.render(physics.data.ptr)]
        _label(panels[0], "RGB", scale=scale)
        if "depth" in timestep.observation:
            panels.append(depth_panel(timestep.observation["depth"], self.height))
            _label(panels[-1], "DEPTH", scale=scale)
        humans = np.stack(self._humans, axis=1) if self._humans[0].size else ()
        topdown = self._map.draw(np.array(self._robot), humans, task.goal, human_colours=self._human_colours,
                                 success_radius=self._success_radius)
        _label(topdown, f"STEP {step}", scale=scale)
        panels.append(topdown)
        row = np.concatenate(panels, axis=1)

        if self._strip is None:
            names = list(self._signal_ranges) if self._signal_ranges is not None else list(signals)
            self._strip = SignalStrip(names, row.shape[1], strip_height(self.height), self._signal_ranges)
        strip = self._strip.draw(signals, step)   # warns of signals it cannot draw
        if self._strip.names:
            row = np.concatenate([row, strip], axis=0)
        frame = np.zeros((row.shape[0] + row.shape[0] % 2, row.shape[1] + row.shape[1] % 2, 3), np.uint8)
        frame[:row.shape[0], :row.shape[1]] = row   # even sizes, as h264's yuv420p needs
        if self._writer is not None:
            self._writer.add(frame)
        else:
            self.frames.append(frame)
        self.num_frames += 1
        return frame

    @property
    def metrics(self) -> dict:
        """The episode's metrics: final if it ended, else so far (`SocialNav.metrics`), as `close` left them
        once closed. ValueError before the first step, or if the env has gone on to another episode before
        `close`."""
        if self._final_metrics is not None:
            return self._final_metrics
        task = self.env.task
        if task.recorder is not self._recorder:
            raise ValueError(f"episode {self.episode_id}: the env has gone on to another episode, and this clip "
                             f"was not closed before it (close() keeps its metrics)")
        return task.episode_metrics if task.episode_metrics is not None else task.metrics()

    def close(self) -> None:
        """Free the RGB camera, and keep the episode's metrics (if it took a step) for `metrics`."""
        task = self.env.task
        if self._final_metrics is None and task.recorder is self._recorder and self._recorder.num_steps:
            self._final_metrics = self.metrics
        self._rgb.close()


def record_episode(env, policy, *, width: int = 320, height: int = 240, max_steps: int | None = None,
                   signals: Mapping[str, tuple[float, float]] | None = None, camera="follow",
                   path=None, fps: float = 8.0) -> EpisodeVideo:
    """Reset ``env``, run ``policy`` until the episode ends (or ``max_steps`` steps), record every state.

    ``policy(timestep)`` returns an action, or ``(action, {name: scalar or vector})`` to fill the signals
    strip. It is also called on the last timestep, for that frame's signals; that action is not taken.
    The video has one frame per timestep (steps + 1). ``width``, ``height``, ``signals`` and ``camera``:
    see `EpisodeVideo`.

    With a ``path``, the frames are written there as they are made, at ``fps`` (a `VideoWriter`: the file
    appears once the episode is recorded, and nothing is left there if it fails), and the clip's ``frames``
    stays empty. The target is checked before the episode starts.
    """
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"max_steps must be >= 0 control steps, got {max_steps}")
    writer = VideoWriter(path, fps) if path is not None else None
    timestep = env.reset()
    clip = EpisodeVideo(env, width, height, camera=camera, signals=signals, writer=writer)
    try:
        with writer if writer is not None else contextlib.nullcontext():   # closed, or aborted on an error
            steps = 0
            while True:
                action, step_signals = _split_policy_output(policy(timestep))
                clip.add(timestep, step_signals)
                if timestep.last() or (max_steps is not None and steps >= max_steps):
                    break
                timestep = env.step(action)
                steps += 1
    finally:
        clip.close()
    return clip


#: Video codec by file suffix (ffmpeg encoder names; the ``imageio-ffmpeg`` wheel's ffmpeg has them all).
CODECS = {".mp4": "h264", ".mkv": "h264", ".mov": "h264", ".avi": "h264", ".webm": "vp9", ".gif": "gif"}


#: Frame rates `write_video` takes, frames per second; a GIF's frame delays are whole hundredths of a second.
FPS_RANGE = (0.1, 1000.0)
GIF_MAX_FPS = 100.0
#: px, the widest or tallest frame libx264 encodes (a 16512 px wide frame failed after its episode was recorded)
H264_MAX_SIDE = 16384


def check_video_target(path, fps: float, frame_size: tuple[int, int] | None = None) -> str:
    """The codec for writing ``path`` at ``fps`` (`write_video`), or a ValueError naming what is wrong:
    a suffix not in `CODECS`, a frame rate outside `FPS_RANGE` (or above `GIF_MAX_FPS` for a GIF),
    something other than a file in the way, a link into a missing folder, or frames of ``frame_size``
    (width, height px) too large for h264 (`H264_MAX_SIDE`). Writes nothing: callers check before recording."""
    path = Path(path)
    codec = CODECS.get(path.suffix.lower())
    if codec is None:
        raise ValueError(f"{path}: unknown video suffix {path.suffix!r}; use one of {', '.join(CODECS)}")
    low, high = FPS_RANGE[0], GIF_MAX_FPS if codec == "gif" else FPS_RANGE[1]
    if not checks.is_finite(fps) or not low <= fps <= high:
        why = " (a GIF's frame delays are whole hundredths of a second)" if codec == "gif" else ""
        raise ValueError(f"fps must be a number of frames per second in [{low:g}, {high:g}]{why}, got {fps!r}")
    if path.exists() and not path.is_file():
        raise ValueError(f"{path}: exists and is not a file; a video cannot be written there")
    if path.is_symlink() and not path.exists() and not path.resolve().parent.is_dir():
        raise ValueError(f"{path}: a symbolic link to {path.resolve()}, whose folder does not exist; a video "
                         f"cannot be written there")
    if frame_size is not None and codec == "h264" and max(frame_size) > H264_MAX_SIDE:
        raise ValueError(f"{path}: frames {frame_size[0]} x {frame_size[1]} px; h264 takes at most {H264_MAX_SIDE} "
                         f"px a side: record smaller panels, or write .webm")
    return codec


class VideoWriter:
    """Frames written to a video file as they come, encoded as `write_video` encodes them, so that a long
    episode is not held in memory (`mjsocial video` of a 500-step episode at the default 320 x 240 peaked at
    1.1 GB with its frames kept in a list and stacked for the encoder, 440 MB written as they came)::

        with video.VideoWriter("episode.mp4", fps=8) as writer:
            for frame in frames:
                writer.add(frame)

    ``path``'s suffix picks the codec (`CODECS`; `check_video_target` says what is refused, at once). The first
    frame fixes the size: every frame is uint8 RGB (H, W, 3) of that size. h264 and VP9 frames of odd width
    or height get one black column or row on the right or at the bottom (yuv420p). The same frames give the
    same file, byte for byte, and the file appears at ``path`` only on `close` after at least one frame
    (replacing a file there): an exception inside the ``with`` block, `abort`, or an encoder failure leaves
    nothing at ``path``.
    """

    def __init__(self, path, fps: float = 8.0):
        self.path = Path(path)
        self.fps = fps
        self.codec = check_video_target(self.path, fps)
        self.num_frames = 0
        self._encoder = None
        self._partial: Path | None = None
        self._shape: tuple[int, ...] | None = None

    def add(self, frame) -> None:
        """Append one uint8 RGB frame (H, W, 3), the size of the first."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[-1] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"{self.path}: frame {self.num_frames} must be a uint8 (H, W, 3) array, got "
                             f"{frame.dtype} {frame.shape}")
        if self._encoder is None:
            self._open(frame.shape)
        elif frame.shape != self._shape:
            raise ValueError(f"{self.path}: frame {self.num_frames} is {frame.shape[0]} x {frame.shape[1]} px (H x W); "
                             f"the video's frames are {self._shape[0]} x {self._shape[1]}")
        if self.codec != "gif" and (frame.shape[0] % 2 or frame.shape[1] % 2):
            frame = np.pad(frame, ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0)))
        self._encoder.add_image(frame)
        self.num_frames += 1

    def _open(self, shape: tuple[int, ...]) -> None:
        import imageio_ffmpeg
        import mediapy

        check_video_target(self.path, self.fps, (shape[1], shape[0]))
        height, width = shape[:2]
        if self.codec != "gif":
            height, width = height + height % 2, width + width % 2
        self.path.parent.mkdir(parents=True, exist_ok=True)
        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
        final = self.path.resolve()   # through a symbolic link to its target, as a direct write would go
        # A fresh short hidden name beside it (not someone's file, and short whatever the target's length;
        # ffmpeg creates it with the usual permissions), with the lower-case suffix ffmpeg and mediapy pick
        # the container by.
        self._partial = final.with_name(f".mjsocial-{secrets.token_hex(4)}.partial{final.suffix.lower()}")
        encoder = mediapy.VideoWriter(self._partial, (height, width), codec=self.codec, fps=float(self.fps),
                                      ffmpeg_args=["-fflags", "+bitexact"])
        try:
            self._encoder = encoder.__enter__()
        except BaseException:
            self._partial.unlink(missing_ok=True)
            raise
        self._shape = tuple(shape)

    def close(self) -> Path:
        """Finish the file and put it at ``path``; returns ``path``. ValueError if no frame was added (nothing
        is written)."""
        if self._encoder is None:
            raise ValueError(f"{self.path}: no frames were added; a video needs at least one")
        encoder, self._encoder = self._encoder, None
        try:
            encoder.close()
            self._partial.replace(self.path.resolve())
        finally:
            self._partial.unlink(missing_ok=True)
        return self.path

    def abort(self) -> None:
        """Stop encoding and leave nothing at ``path`` (a file already there stays as it was)."""
        encoder, self._encoder = self._encoder, None
        try:
            if encoder is not None:
                encoder.close()
        finally:
            if self._partial is not None:
                self._partial.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, error_type, error, traceback) -> None:
        if error_type is None:
            self.close()
        else:
            self.abort()


def write_video(frames, path, fps: float = 8.0) -> Path:
    """Write uint8 RGB frames (T, H, W, 3), an array or a sequence of (H, W, 3) frames, to ``path``, encoded
    by its suffix (`CODECS`): h264 in .mp4, .mkv, .mov or .avi, VP9 in .webm, a palette GIF in .gif
    (`check_video_target` says what is refused). Uses the ffmpeg binary of the ``imageio-ffmpeg`` wheel.
    Returns the path; a file already there is replaced.

    h264 and VP9 are written as yuv420p, the pixel format players and browsers take, which needs even
    sizes: frames of odd width or height get one black column or row on the right or at the bottom. The
    same frames give the same file, byte for byte (the muxers' bit-exact mode: Matroska and WebM would
    otherwise draw random ids). The file appears only once complete: an encoder failure leaves nothing
    at ``path``. `VideoWriter` writes frames as they come, without holding them all.
    """
    if isinstance(frames, np.ndarray):
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
            raise ValueError(f"frames must be a non-empty uint8 (T, H, W, 3) array, got {frames.dtype} "
                             f"{frames.shape}")
    elif len(frames := list(frames)) == 0:
        raise ValueError("frames must be a non-empty uint8 (T, H, W, 3) array or sequence of (H, W, 3) frames, "
                         "got none")
    with VideoWriter(path, fps) as writer:
        for frame in frames:   # not stacked: a list of frames is not copied into one array
            writer.add(frame)
    return writer.path


def read_video(path) -> np.ndarray:
    """Decode a video file into uint8 RGB frames (T, H, W, 3), with the ``imageio-ffmpeg`` wheel's ffmpeg.

    (``mediapy.read_video`` passes ``-vsync``, an option the wheel's ffmpeg 9 no longer has.)
    """
    import imageio_ffmpeg

    # One frame out per frame stored: ffmpeg's default constant-rate output repeats the frames of a GIF
    # shorter than its default rate's first second (a 1-frame GIF came back as 13 frames).
    reader = imageio_ffmpeg.read_frames(str(path), output_params=["-fps_mode", "passthrough"])
    width, height = next(reader)["size"]
    frames = [np.frombuffer(buffer, np.uint8).reshape(height, width, 3) for buffer in reader]
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8)
