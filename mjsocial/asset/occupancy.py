"""Rasterise scene geometry into the navigability map's grid.

Two sources of occupancy, so that the decomposition can be measured against the original mesh:
- `surface_cells`: cells under any point of a triangle soup inside a height band (walls project to their
  outline, horizontal surfaces such as table tops fill in, open scan surfaces work as they are);
- `hull_cells`: cells under the cross-section of convex hulls with the band (filled, exact for convex parts).
The floor itself is found the same way: cells under horizontal surface near the floor height.

Everything is in the MuJoCo world frame, metres, Z up.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError


@dataclasses.dataclass(frozen=True)
class Grid:
    """origin: (2,) corner of cell (0, 0), metres; shape: (rows along y, cols along x)."""

    origin: np.ndarray
    resolution: float
    shape: tuple[int, int]

    @classmethod
    def covering(cls, lo_xy, hi_xy, resolution: float, pad_cells: int = 4) -> "Grid":
        lo = np.floor(np.asarray(lo_xy, float) / resolution) * resolution - pad_cells * resolution
        hi = np.asarray(hi_xy, float) + pad_cells * resolution
        cols, rows = np.ceil((hi - lo) / resolution).astype(int)
        return cls(origin=lo, resolution=float(resolution), shape=(int(rows), int(cols)))

    def mark(self, xy: np.ndarray, out: np.ndarray) -> None:
        """Set ``out`` at the cells containing the (N, 2) points ``xy``."""
        j = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        ok = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
        out[i[ok], j[ok]] = True

    def centres(self, i0, i1, j0, j1) -> tuple[np.ndarray, np.ndarray]:
        xs = self.origin[0] + (np.arange(j0, j1) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(i0, i1) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)


def sample_triangles(tris: np.ndarray, step: float, chunk: int = 200_000):
    """Yield points on (T, 3, 3) triangles on a barycentric lattice no coarser than ``step`` metres."""
    edge = np.max(np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2), axis=1)
    n = np.maximum(1, np.ceil(edge / step)).astype(np.int64)
    for k in np.unique(n):
        u, v = np.meshgrid(np.arange(k + 1), np.arange(k + 1))
        keep = u + v <= k
        u, v = u[keep] / k, v[keep] / k  # (P,)
        sel = np.flatnonzero(n == k)
        per = max(1, chunk // len(u))
        for s in range(0, len(sel), per):
            t = tris[sel[s:s + per]]
            a, b, c = t[:, 0, None], t[:, 1, None], t[:, 2, None]
            yield (a + u[None, :, None] * (b - a) + v[None, :, None] * (c - a)).reshape(-1, 3)


def surface_cells(vertices: np.ndarray, faces: np.ndarray, grid: Grid, z_lo: float, z_hi: float,
                  horizontal_only: bool = False) -> np.ndarray:
    """(H, W) bool: cells under any surface point with ``z_lo <= z <= z_hi``.

    horizontal_only: keep only faces within 45° of horizontal, to find floor. Either winding counts:
    scans and exported meshes often have their floor normals pointing down.
    """
    tris = vertices[faces]
    zmin, zmax = tris[..., 2].min(axis=1), tris[..., 2].max(axis=1)
    keep = (zmax >= z_lo) & (zmin <= z_hi)
    if horizontal_only:
        normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        norm = np.linalg.norm(normal, axis=1)
        keep &= np.abs(normal[:, 2]) > np.sqrt(0.5) * np.maximum(norm, 1e-12)
    out = np.zeros(grid.shape, dtype=bool)
    for pts in sample_triangles(tris[keep], 0.5 * grid.resolution):
        pts = pts[(pts[:, 2] >= z_lo) & (pts[:, 2] <= z_hi)]
        grid.mark(pts[:, :2], out)
    return out


def hull_section(vertices: np.ndarray, faces: np.ndarray, z_lo: float, z_hi: float) -> np.ndarray | None:
    """(K, 2) vertices of the convex polygon where a convex hull meets the band, or None if it misses."""
    pts = [vertices[(vertices[:, 2] >= z_lo) & (vertices[:, 2] <= z_hi), :2]]
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    p, q = vertices[edges[:, 0]], vertices[edges[:, 1]]
    for z in (z_lo, z_hi):
        cross = (p[:, 2] - z) * (q[:, 2] - z) < 0
        t = (z - p[cross, 2]) / (q[cross, 2] - p[cross, 2])
        pts.append(p[cross, :2] + t[:, None] * (q[cross, :2] - p[cross, :2]))
    pts = np.concatenate(pts)
    if len(pts) == 0:
        return None
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):  # degenerate (a segment or a point): keep the points as they are
        return pts


def hull_cells(hulls, grid: Grid, z_lo: float, z_hi: float) -> np.ndarray:
    """(H, W) bool: cells touched by the band cross-section of any (vertices, faces) convex hull.

    A cell counts as touched when its centre lies within half a cell of the section polygon.
    """
    out = np.zeros(grid.shape, dtype=bool)
    r = grid.resolution
    for vertices, faces in hulls:
        poly = hull_section(np.asarray(vertices, float), np.asarray(faces), z_lo, z_hi)
        if poly is None:
            continue
        lo = np.floor((poly.min(axis=0) - grid.origin) / r).astype(int) - 1
        hi = np.ceil((poly.max(axis=0) - grid.origin) / r).astype(int) + 1
        j0, i0 = np.maximum(lo, 0)
        j1, i1 = np.minimum(hi, (grid.shape[1], grid.shape[0]))
        if j0 >= j1 or i0 >= i1:
            continue
        if len(poly) < 3:
            grid.mark(poly, out)
            continue
        x, y = grid.centres(i0, i1, j0, j1)
        inside = np.ones(x.shape, dtype=bool)
        # ConvexHull vertices are counter-clockwise: inside is left of every edge, by up to r/2 outside.
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            d = b - a
            length = np.hypot(*d)
            if length == 0:
                continue
            inside &= (d[0] * (y - a[1]) - d[1] * (x - a[0])) / length >= -0.5 * r
        out[i0:i1, j0:j1] |= inside
    return out


def floor_cells(vertices: np.ndarray, faces: np.ndarray, grid: Grid, floor_height: float,
                tolerance: float, close_gaps_m: float) -> np.ndarray:
    """(H, W) bool: cells with walkable floor (horizontal surface within ``tolerance`` m of the floor height).

    Gaps narrower than ``close_gaps_m`` (scan holes, lattice seams) are closed; the map's edge stays open.
    """
    floor = surface_cells(vertices, faces, grid, floor_height - tolerance, floor_height + tolerance,
                          horizontal_only=True)
    k = max(1, int(round(close_gaps_m / grid.resolution)))
    if k > 1:
        floor = ndimage.binary_closing(floor, structure=np.ones((k, k), bool), border_value=0) | floor
    return floor
