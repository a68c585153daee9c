"""Geometry helpers for the scene tests: manifold conversion, boxes, a 2-D occupancy rasteriser."""

import manifold3d
import numpy as np
import trimesh


def to_manifold(mesh: trimesh.Trimesh) -> manifold3d.Manifold:
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32),
                                               tri_verts=np.asarray(mesh.faces, np.uint32)))


def box(lo, hi) -> manifold3d.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return manifold3d.Manifold.cube(hi - lo).translate(lo)


def occupancy(solids, x0, y0, nx, ny, res, z_band):
    """(nx, ny) bool grid, True where a solid is present in the height band ``z_band`` (m) above
    cell centre (x0 + (i + 0.5) res, y0 + (j + 0.5) res)."""
    xs = x0 + (np.arange(nx) + 0.5) * res
    ys = y0 + (np.arange(ny) + 0.5) * res
    occ = np.zeros((nx, ny), dtype=bool)
    slab = box([x0 - 1, y0 - 1, z_band[0]], [x0 + nx * res + 1, y0 + ny * res + 1, z_band[1]])
    for solid in solids:
        shadow = (to_manifold(solid) ^ slab).project()
        if shadow.is_empty():
            continue
        (bx0, by0), (bx1, by1) = shadow.bounds()[:2], shadow.bounds()[2:]
        ix = np.nonzero((xs >= bx0) & (xs <= bx1))[0]
        iy = np.nonzero((ys >= by0) & (ys <= by1))[0]
        if not ix.size or not iy.size:
            continue
        px, py = np.meshgrid(xs[ix], ys[iy], indexing="ij")
        inside = np.zeros(px.shape, dtype=bool)
        for ring in shadow.to_polygons():                # even-odd rule over all contours
            ring = np.asarray(ring)
            a, b = ring, np.roll(ring, -1, axis=0)
            for (ax, ay), (bx, by) in zip(a, b):
                if ay == by:
                    continue
                crosses = ((ay > py) != (by > py)) & (px < (bx - ax) * (py - ay) / (by - ay) + ax)
                inside ^= crosses
        occ[ix[0]:ix[-1] + 1, iy[0]:iy[-1] + 1] |= inside
    return occ
