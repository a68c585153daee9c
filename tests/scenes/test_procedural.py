"""Procedural apartments: determinism, area classes, open doorways, connectivity, solids, scan-like."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

from mjsocial.constants import AREA_CLASSES, ROBOT_HEIGHT, ROBOT_RADIUS, STEP_HEIGHT, area_class
from mjsocial.scenes import furniture, generate_apartment
from mjsocial.scenes.floorplan import INTERIOR_WALL, generate_plan

from scene_geometry import box, occupancy, to_manifold

_RES = 0.05   # m, occupancy grid resolution


def test_same_seed_is_bit_identical():
    a, b = generate_apartment(7, "medium"), generate_apartment(7, "medium")
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()
    assert len(a.solid_parts) == len(b.solid_parts)
    for p, q in zip(a.solid_parts, b.solid_parts):
        assert p.vertices.tobytes() == q.vertices.tobytes() and p.faces.tobytes() == q.faces.tobytes()
    assert a.source == b.source == {"generator": "procedural", "seed": 7, "area_class": "medium",
                                    "scan_like": False, "version": 1}
    assert generate_apartment(8, "medium").mesh.vertices.tobytes() != a.mesh.vertices.tobytes()


def test_same_seed_in_a_fresh_process_is_bit_identical():
    code = ("import hashlib; from mjsocial.scenes import generate_apartment; "
            "m = generate_apartment(5, 'small').mesh; "
            "print(hashlib.sha256(m.vertices.tobytes() + m.faces.tobytes()).hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    m = generate_apartment(5, "small").mesh
    assert out.strip() == hashlib.sha256(m.vertices.tobytes() + m.faces.tobytes()).hexdigest()


def test_area_class_matches(apartments):
    for (cls, seed), scene in apartments.items():
        assert area_class(scene.floor_area) == cls, (cls, seed, scene.floor_area)
        assert scene.name == f"apt-{cls}-{seed}"
        assert scene.floor_height == 0.0 and not scene.scan_like


def test_floor_slab_top_at_zero(apartments):
    for scene in apartments.values():
        zmin, zmax = scene.mesh.bounds[:, 2]
        assert zmin == pytest.approx(-0.05) and zmax == pytest.approx(2.5)
        for part in scene.solid_parts:
            assert part.bounds[0, 2] >= -1e-9


def test_doorway_widths_and_normals(apartments):
    for scene in apartments.values():
        assert scene.doorways
        for d in scene.doorways:
            assert 0.9 - 1e-9 <= d.width <= 1.2 + 1e-9
            assert np.linalg.norm(d.normal) == pytest.approx(1.0) and np.count_nonzero(d.normal) == 1


def test_every_doorway_is_open(apartments):
    """No solid part touches a 0.9 m x 2 m passage through a doorway reaching 1 m out on both sides."""
    for key, scene in apartments.items():
        solids = [to_manifold(p) for p in scene.solid_parts]
        for d in scene.doorways:
            across = INTERIOR_WALL / 2 + 1.0
            half = np.where(d.normal != 0, across, 0.449)   # 1 mm off jambs of a 0.9 m door
            passage = box([*(d.center - half), 0.001], [*(d.center + half), 2.0])
            for s in solids:
                assert (s ^ passage).volume() < 1e-6, (key, d.center)


def test_rooms_connected_through_doors():
    for cls in AREA_CLASSES:
        for seed in range(10):
            plan = generate_plan(np.random.default_rng(seed), cls)
            reached, frontier = {0}, [0]
            while frontier:
                r = frontier.pop()
                for door in plan.doors:
                    if r in door.rooms:
                        other = door.rooms[1] if door.rooms[0] == r else door.rooms[0]
                        if other not in reached:
                            reached.add(other)
                            frontier.append(other)
            assert reached == set(range(len(plan.rooms))), (cls, seed)


def test_robot_reaches_every_doorway_and_most_floor(apartments):
    """On the robot's occupancy (solids between step and robot height, inflated by its radius), both
    sides of every doorway lie in one free region that holds nearly all free floor."""
    for key, scene in apartments.items():
        (x0, y0, _), (x1, y1, _) = scene.mesh.bounds
        nx, ny = int(np.ceil((x1 - x0) / _RES)), int(np.ceil((y1 - y0) / _RES))
        occ = occupancy(scene.solid_parts, x0, y0, nx, ny, _RES, (STEP_HEIGHT, ROBOT_HEIGHT))
        free = ndimage.distance_transform_edt(~occ) * _RES > ROBOT_RADIUS + _RES
        labels, _ = ndimage.label(free)
        seen = set()
        for d in scene.doorways:
            for sign in (-1, 1):
                p = d.center + sign * 0.6 * d.normal
                seen.add(labels[int((p[0] - x0) / _RES), int((p[1] - y0) / _RES)])
        assert 0 not in seen and len(seen) == 1, key
        assert np.count_nonzero(labels == seen.pop()) >= 0.95 * np.count_nonzero(free), key


def test_solid_parts_are_watertight(apartments):
    for scene in apartments.values():
        for part in scene.solid_parts:
            assert part.is_watertight and part.volume > 0


@pytest.mark.parametrize("make, max_fill", [
    (lambda r: furniture.sofa(r), 0.75),
    (lambda r: furniture.table(r), 0.25),
    (lambda r: furniture.chair(), 0.40),
    (lambda r: furniture.bed(r), 0.85),
    (lambda r: furniture.shelf(r), 0.40),
    (lambda r: furniture.counter(r, l_shaped=True), 0.85),
])
def test_furniture_is_non_convex_and_on_the_floor(make, max_fill):
    rng = np.random.default_rng(0)
    for _ in range(3):
        piece = make(rng)
        for solid in piece.solids():
            assert solid.is_watertight
            assert solid.bounds[0, 2] == pytest.approx(0.0)
        (solid,) = piece.solids()
        assert solid.volume < max_fill * solid.convex_hull.volume, piece.name


def test_dining_set_is_table_and_chairs():
    piece = furniture.dining_set(np.random.default_rng(1))
    solids = piece.solids()
    assert len(solids) in (3, 5) and all(s.is_watertight for s in solids)
    for a in range(len(solids)):
        for b in range(a + 1, len(solids)):
            assert (to_manifold(solids[a]) ^ to_manifold(solids[b])).volume() < 1e-9


@pytest.mark.parametrize("cls, min_faces", [("small", 100_000), ("large", 500_000)])
def test_scan_like(cls, min_faces):
    clean, scan = generate_apartment(4, cls), generate_apartment(4, cls, scan_like=True)
    assert len(scan.mesh.faces) >= min_faces
    assert not scan.mesh.is_watertight
    assert scan.solid_parts is None and scan.scan_like and scan.name == f"apt-{cls}-4-scan"
    assert scan.source["scan_like"] is True
    assert scan.floor_area == clean.floor_area
    assert [d.center.tolist() for d in scan.doorways] == [d.center.tolist() for d in clean.doorways]
    assert np.all(np.abs(scan.mesh.bounds - clean.mesh.bounds) <= 0.0051)
    # the floor under each doorway is intact
    m = scan.mesh
    floor = (np.abs(m.triangles_center[:, 2]) < 0.01) & (m.face_normals[:, 2] > 0.9)
    for d in scan.doorways:
        near = floor & np.all(np.abs(m.triangles_center[:, :2] - d.center) < 0.4, axis=1)
        assert m.area_faces[near].sum() == pytest.approx(0.8 * 0.8, rel=0.1)


def test_scan_like_is_deterministic():
    a, b = generate_apartment(2, "small", scan_like=True), generate_apartment(2, "small", scan_like=True)
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()


@pytest.mark.parametrize("args, needle", [((0, "huge"), "'huge'"), ((-1, "small"), "-1"),
                                          ((1.5, "small"), "1.5")])
def test_bad_arguments(args, needle):
    with pytest.raises(ValueError, match=needle):
        generate_apartment(*args)


def test_import_mjsocial_stays_cheap():
    code = "import sys, mjsocial; print('trimesh' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_floor_area_is_the_rooms_plus_the_door_gaps():
    """The interior is rooms plus interior walls; the floor area leaves out the walls but not their door
    gaps, so it is the sum of the room rectangles and the gaps' footprints."""
    for cls in AREA_CLASSES:
        for seed in range(6):
            plan = generate_plan(np.random.default_rng(seed), cls)
            rooms = sum((r.rect.x1 - r.rect.x0) * (r.rect.y1 - r.rect.y0) for r in plan.rooms)
            gaps = sum((d.gap.x1 - d.gap.x0) * (d.gap.y1 - d.gap.y0) for d in plan.doors)
            assert plan.floor_area == pytest.approx(rooms + gaps, abs=1e-6), (cls, seed)


def _furnished(seed, cls):
    """The plan and the placed furniture of ``generate_apartment(seed, cls)`` (same random streams)."""
    from mjsocial.scenes import procedural

    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
    plan = generate_plan(rng, cls)
    return plan, procedural.furnish(plan, rng)


def test_furniture_keeps_clear_of_doors_walls_and_other_pieces():
    """Every piece lies in one room at least 2 cm from its walls (0.9 m for free-standing tables), at least
    10 cm from every other piece, and outside each doorway's approach: the gap widened by 0.1 m along the
    wall and reaching 1 m out from both wall faces."""
    wall_gap, piece_gap, free_margin, clearance = 0.02, 0.10, 0.90, 1.0
    for cls in AREA_CLASSES:
        for seed in range(12):
            plan, pieces = _furnished(seed, cls)
            assert pieces, (cls, seed)
            rects = [p.footprint() for p in pieces]
            for piece, (x0, y0, x1, y1) in zip(pieces, rects):
                where = (cls, seed, piece.name)
                rooms = [r.rect for r in plan.rooms if r.rect.x0 <= x0 and x1 <= r.rect.x1
                         and r.rect.y0 <= y0 and y1 <= r.rect.y1]
                assert len(rooms) == 1, where
                room = rooms[0]
                to_walls = min(x0 - room.x0, room.x1 - x1, y0 - room.y0, room.y1 - y1)
                assert to_walls >= wall_gap - 1e-9, where
                if piece.name in ("dining_set", "table", "coffee_table"):
                    assert to_walls >= free_margin - 1e-9, where
                for door in plan.doors:
                    (cx, cy), width = door.doorway.center, door.doorway.width
                    across, along = INTERIOR_WALL / 2 + clearance, width / 2 + 0.1
                    hx, hy = (across, along) if door.doorway.normal[0] != 0 else (along, across)
                    apart = x1 <= cx - hx or cx + hx <= x0 or y1 <= cy - hy or cy + hy <= y0
                    assert apart, (where, door.doorway.center)
            for a in range(len(rects)):
                for b in range(a + 1, len(rects)):
                    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = rects[a], rects[b]
                    gap = max(bx0 - ax1, ax0 - bx1, by0 - ay1, ay0 - by1)
                    assert gap >= piece_gap - 1e-9, (cls, seed, pieces[a].name, pieces[b].name, gap)


def test_placed_turns_counter_clockwise_after_mirroring_in_x():
    """A 2 m x 1 m piece with its back panel at y = 0 and an arm at x = 0: turned k quarter turns counter-
    clockwise its back faces the south, east, north, west wall in turn (as `_candidate` assumes)."""
    back = [0.0, 0.0, 0.0, 2.0, 0.05, 2.0]
    arm = [0.0, 0.0, 0.0, 0.2, 1.0, 0.6]
    seat = [0.0, 0.0, 0.0, 2.0, 1.0, 0.4]
    piece = furniture.Piece("test", (np.array([[b[:3], b[3:]] for b in (back, arm, seat)]),))
    # (turns, mirror) -> expected (x0, y0, x1, y1) of the back panel and of the arm, placed at (10, 20).
    expected = {
        (0, False): ((10.0, 20.0, 12.0, 20.05), (10.0, 20.0, 10.2, 21.0)),
        (1, False): ((10.95, 20.0, 11.0, 22.0), (10.0, 20.0, 11.0, 20.2)),   # back on the east side
        (2, False): ((10.0, 20.95, 12.0, 21.0), (11.8, 20.0, 12.0, 21.0)),   # back on the north side
        (3, False): ((10.0, 20.0, 10.05, 22.0), (10.0, 21.8, 11.0, 22.0)),   # back on the west side
        (0, True): ((10.0, 20.0, 12.0, 20.05), (11.8, 20.0, 12.0, 21.0)),    # arm moved to the other end
        (1, True): ((10.95, 20.0, 11.0, 22.0), (10.0, 21.8, 11.0, 22.0)),
    }
    for (turns, mirror), (want_back, want_arm) in expected.items():
        placed = piece.placed(turns, (10.0, 20.0), mirror)
        boxes = placed.parts[0]
        got = [(lo[0], lo[1], hi[0], hi[1]) for lo, hi in boxes[:2]]
        np.testing.assert_allclose(got, [want_back, want_arm], atol=1e-9, err_msg=str((turns, mirror)))
        np.testing.assert_allclose(boxes[:, :, 2], piece.parts[0][:, :, 2])     # heights unchanged


def test_scan_noise_has_the_documented_spread():
    """Vertices on the floor slab's top (z = 0, normal +z) are displaced in z by Gaussian noise of
    std 2.5 mm clipped at +-5 mm: the clipped spread is ~2.3 mm, never above 5 mm."""
    mesh = generate_apartment(2, "small", scan_like=True).mesh
    z = mesh.vertices[:, 2]
    floor = z[np.abs(z) < 0.0055]
    assert len(floor) > 5000
    rng = np.random.default_rng(0)
    expected = np.clip(rng.normal(0.0, 0.0025, 1_000_000), -0.005, 0.005).std()
    assert 0.8 * expected < floor.std() < 1.2 * expected
    assert np.abs(floor).max() <= 0.0055
