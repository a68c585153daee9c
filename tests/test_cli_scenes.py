"""`mjsocial scenes build` and `mjsocial scenes info` through the command line."""

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjsocial import cli, dataset
from mjsocial.asset.navmap import NavMap
from mjsocial.asset.scene_asset import SceneAsset
from mjsocial.episodes import read_split

SHIPPED = Path(__file__).resolve().parents[1] / "assets" / "splits"


def test_info_describes_the_shipped_scenes(capsys):
    assert cli.main(["scenes", "info", str(SHIPPED)]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0].split()
    assert header[:6] == ["scene", "area_m2", "class", "hulls", "stolen_floor_pct", "doorways"]
    assert "build_s" in header
    assert "floor_z_m" in header    # where the robot stands: a mesh file's floor is detected, and may be wrong
    assert all(row["floor_z_m"] == 0.0 for row in dataset.read_summaries(SHIPPED))
    for split in ("train", "val", "test"):
        for area in ("small", "medium", "large"):
            assert f"{split}-" in out and area in out


def test_a_reader_that_goes_away_is_not_an_error():
    """``mjsocial scenes info --json DIR | head``: the pipe closed before the output was written. It printed
    "mjsocial: error: [Errno 32] Broken pipe"; now it stops quietly with the shell's SIGPIPE status."""
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    child = subprocess.Popen([sys.executable, "-m", "mjsocial.cli", "scenes", "info", "--json", str(DEFAULT_DATA_DIR)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             env={**{k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"},  # buffered
                                  "MUJOCO_GL": "egl"})
    child.stdout.close()   # no reader left: the child's first write fails
    _, err = child.communicate(timeout=120)
    assert (child.returncode, err.decode()) == (141, "")


def test_navigable_floor_cut_off_from_the_episodes_is_reported():
    """A room behind a doorway narrower than the robot was dropped without a word: the episodes are drawn in
    the largest region only, while navigable_m2 counted both rooms."""
    from mjsocial.asset.navmap import NavMap

    free = np.zeros((80, 170), bool)
    free[:, :80] = True    # 4 x 4 m
    free[:, 90:] = True    # 4 x 4 m, behind a 0.5 m wall with no door
    free[:40, 90:] = False   # now 4 x 2 m
    two_rooms = NavMap(free=free, origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)
    areas = two_rooms.component_areas()[1:]
    assert len(areas) == 2 and dataset.unreachable_area(two_rooms) == pytest.approx(areas.min())
    assert 2.0 < dataset.unreachable_area(two_rooms) < 8.0 > dataset.UNREACHABLE_REPORT_M2
    one_room = NavMap(free=free[:, :80].copy(), origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)
    assert dataset.unreachable_area(one_room) == 0.0
    rows = dataset.read_summaries(SHIPPED)
    assert all(row["unreachable_m2"] <= 0.1 for row in rows)   # slivers of a few cells at most


def test_verbose_logs_mjsocial_not_pyopengls_info(monkeypatch):
    """-v shows progress; PyOpenGL's INFO line about its missing C speed-ups read like an error."""
    monkeypatch.setattr(logging.getLogger("OpenGL"), "level", logging.NOTSET)
    assert cli.main(["-v", "scenes", "info", str(SHIPPED)]) == 0
    assert logging.getLogger("OpenGL").level == logging.WARNING


@pytest.mark.slow
def test_build_regenerates_the_shipped_scene_bit_for_bit(tmp_path, capsys, monkeypatch):
    """From seed to CoACD hulls, navmap and episodes, with an empty cache: the same bytes as the
    shipped `assets/splits` (regenerate those with the commands in assets/README.md after a change
    that is meant to alter them)."""
    monkeypatch.setenv("MJSOCIAL_CACHE", str(tmp_path / "cache"))
    assert cli.main(["scenes", "build", "--split", "val", "--num-scenes", "1", "--area-classes", "small",
                     "--episodes-per-scene", "10", "--workers", "1", "--out", str(tmp_path)]) == 0
    assert "wrote 1 scene(s) and 10 episode(s)" in capsys.readouterr().out
    scene_dir = tmp_path / "scenes" / "val-000-small"
    asset = SceneAsset.load(scene_dir)
    assert asset.quality["ok"] and (scene_dir / "scene.xml").read_text().startswith("<mujoco")
    episodes = read_split(tmp_path, "val")
    assert len(episodes) == 10 and {e.scene_id for e in episodes} == {"val-000-small"}
    for rel in ("val/content/val-000-small.json.gz", "scenes/val-000-small/hulls.npz",
                "scenes/val-000-small/navmap.npz", "scenes/val-000-small/visual.npz"):
        assert (tmp_path / rel).read_bytes() == (SHIPPED / rel).read_bytes(), rel


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    assert cli.main(["scenes", "info", str(tmp_path)]) == 2
    assert "no scenes/ directory" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["scenes", "build", "--split", "holdout", "--out", str(tmp_path)])
    assert "invalid choice: 'holdout'" in capsys.readouterr().err
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(tmp_path / "missing.glb"),
                     "--out", str(tmp_path / "o")]) == 2
    assert "missing.glb" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_split_spec_and_build_split_refuse_bad_counts_naming_the_field(tmp_path):
    """The library's own checks, for callers that do not go through the command line."""
    for field, value, least in (("num_scenes", 0, 1), ("episodes_per_scene", -1, 0)):   # 0 episodes: scenes only
        with pytest.raises(ValueError, match=f"SplitSpec.{field} must be an integer >= {least}, got {value}"):
            dataset.SplitSpec(split="val", **{"num_scenes": 1, "episodes_per_scene": 1, field: value})
    with pytest.raises(ValueError, match="workers must be an integer >= 1, got 0"):
        dataset.build_split(tmp_path / "o", dataset.SplitSpec(split="val", num_scenes=1, episodes_per_scene=1),
                            workers=0)
    assert not (tmp_path / "o").exists()


def test_two_mesh_files_of_one_name_are_refused_before_building(tmp_path, capsys):
    """Both would be written to scenes/scene and content/scene.json.gz, the second over the first."""
    first, second = tmp_path / "a" / "scene.obj", tmp_path / "b" / "scene.obj"
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(first), str(second),
                     "--out", str(tmp_path / "o")]) == 2
    assert f"mesh files {first} and {second} would both be scene 'scene'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_mesh_scene_another_split_uses_is_refused_before_building(tmp_path, capsys):
    """scenes/ is shared by the splits: a mesh of the same name built for test replaced val's scene under
    val's episodes (found by an audit: val then loaded against the other mesh)."""
    import shutil

    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    out = tmp_path / "o"
    shutil.copytree(DEFAULT_DATA_DIR, out)
    shutil.rmtree(out / "test")   # a new split, beside val and train
    scenes = sorted(p.name for p in (out / "scenes").iterdir())
    mesh = tmp_path / "val-000-small.obj"   # nothing is read: refused before any work
    assert cli.main(["scenes", "build", "--split", "test", "--mesh", str(mesh), "--out", str(out)]) == 2
    assert ("split 'val' has episodes in scene(s) val-000-small; building split 'test' would replace them"
            in capsys.readouterr().err)
    assert sorted(p.name for p in (out / "scenes").iterdir()) == scenes


def test_procedural_options_with_mesh_files_are_refused(tmp_path, capsys):
    """--num-scenes, --area-classes and --scan-like were silently ignored with --mesh."""
    mesh = tmp_path / "flat.obj"
    for extra in (["--num-scenes", "5"], ["--area-classes", "large"], ["--scan-like"]):
        assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), *extra,
                         "--out", str(tmp_path / "o")]) == 2
        assert f"{extra[0]}: for procedural scenes, not with --mesh" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_mesh_file_is_named_as_its_episodes_look_its_scene_up():
    """rooms.v2.obj was built as scene 'rooms.v2' and looked up as 'rooms' (HM3D names its files so)."""
    from mjsocial.episodes import scene_name
    from mjsocial.scenes import mesh_scene_name

    for path, name in (("data/rooms.v2.obj", "rooms"), ("hm3d/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", "TEEsavR23oF"),
                       ("my room.glb", "my room"), ("scene.obj", "scene")):
        assert mesh_scene_name(path) == name == scene_name(mesh_scene_name(path))
    with pytest.raises(ValueError, match=r"mesh file .hidden.obj: its name has nothing before the first dot"):
        mesh_scene_name(".hidden.obj")


def test_two_mesh_files_named_alike_up_to_a_dot_are_refused(tmp_path, capsys):
    first, second = tmp_path / "rooms.v1.obj", tmp_path / "rooms.v2.obj"
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(first), str(second),
                     "--out", str(tmp_path / "o")]) == 2
    assert f"mesh files {first} and {second} would both be scene 'rooms'" in capsys.readouterr().err


def test_a_single_triangle_is_refused_naming_the_file_and_leaves_no_scene(tmp_path, capsys):
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    out = tmp_path / "o"
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), "--out", str(out)]) == 2
    assert f"mesh file {mesh}: its triangles have 3 distinct corners" in capsys.readouterr().err
    assert not (out / "scenes" / "tri" / "scene.json").exists()


def test_every_mesh_file_is_checked_before_the_first_is_decomposed(tmp_path, capsys, monkeypatch):
    """A bad second file failed only after the first one's decomposition (minutes)."""
    import trimesh

    good, bad = tmp_path / "room.obj", tmp_path / "tri.obj"
    trimesh.creation.box([4.0, 3.0, 0.1]).export(good)
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")

    def decompose(*args, **kwargs):
        raise AssertionError("a scene was decomposed before every file was checked")

    monkeypatch.setattr(dataset, "build_scene_asset", decompose)
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(good), str(bad), "--out",
                     str(tmp_path / "o")]) == 2
    assert f"mesh file {bad}: its triangles have 3 distinct corners" in capsys.readouterr().err


def test_the_build_warns_of_floor_cut_off_from_the_episodes(tmp_path, monkeypatch, caplog):
    """Through `build_split`, its decomposition replaced by a shipped asset on a map of two rooms with no
    way between them."""
    import dataclasses

    import trimesh
    from mjsocial.asset.navmap import NavMap

    free = np.zeros((80, 170), bool)
    free[:, :80] = True
    free[40:, 90:] = True
    two_rooms = NavMap(free=free, origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)
    shipped = SceneAsset.load(SHIPPED / "scenes" / "val-000-small")
    monkeypatch.setattr(dataset, "build_scene_asset", lambda scene, *args, **kwargs: dataclasses.replace(
        shipped, name=scene.name, navmap=two_rooms, floor_height=0.0))
    mesh = tmp_path / "room.obj"
    trimesh.creation.box([4.0, 3.0, 0.1]).export(mesh)
    with caplog.at_level("WARNING", logger="mjsocial.dataset"):
        [row] = dataset.build_split(tmp_path / "o", dataset.SplitSpec(split="val", num_scenes=1, episodes_per_scene=2),
                                    mesh_files=[mesh])
    cut_off = dataset.unreachable_area(two_rooms)
    assert row["unreachable_m2"] == round(cut_off, 1) and cut_off > 1.0
    assert f"scene room: {cut_off:.1f} m² of its navigable floor is cut off" in caplog.text


def test_a_scene_that_fails_leaves_nothing_written(tmp_path, monkeypatch):
    """The second of two scenes fails its episode sampling: the first's asset was saved already, and no
    split was written, so its episodes were lost and `scenes info` listed a scene no split uses."""
    import dataclasses

    import trimesh
    from mjsocial.episodes import EpisodeSamplingError

    shipped = SceneAsset.load(SHIPPED / "scenes" / "val-000-small")
    monkeypatch.setattr(dataset, "build_scene_asset",
                        lambda scene, *args, **kwargs: dataclasses.replace(shipped, name=scene.name))
    from mjsocial import episodes

    real = episodes.sample_episodes

    def sample(navmap, *, scene_id, **kwargs):
        if scene_id == "closet":
            raise EpisodeSamplingError(f"scene {scene_id!r}: no start and goal found")
        return real(navmap, scene_id=scene_id, **kwargs)

    monkeypatch.setattr(episodes, "sample_episodes", sample)
    meshes = [tmp_path / "room.obj", tmp_path / "closet.obj"]
    for mesh in meshes:
        trimesh.creation.box([4.0, 3.0, 0.1]).export(mesh)
    with pytest.raises(EpisodeSamplingError, match="closet"):
        dataset.build_split(tmp_path / "o", dataset.SplitSpec(split="val", num_scenes=1, episodes_per_scene=1),
                            mesh_files=meshes)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").rglob("*.json*"))


def _asset(vertices, faces) -> SceneAsset:
    free = np.ones((20, 20), bool)
    return SceneAsset(name="tri", visual_vertices=np.array(vertices, float), visual_faces=np.array(faces),
                      hulls=[], navmap=NavMap(free, np.zeros(2), 0.05, 0.25), floor_height=0.0, doorways=[],
                      info={"source": {"generator": "test"}})


def test_a_scene_mujoco_refuses_leaves_no_scene_json(tmp_path):
    """`scenes info` lists every directory with a scene.json: a failed scene must not have one."""
    directory = tmp_path / "scenes" / "tri"
    with pytest.raises(ValueError, match=r"scene 'tri' \(source \{'generator': 'test'\}\): MuJoCo cannot "
                                         r"compile its MJCF: .*at least 4 vertices"):
        dataset.save_asset(_asset([[0, 0, 1], [1, 0, 1], [0, 1, 1]], [[0, 1, 2]]), directory)   # off the floor
    assert not (directory / "scene.json").exists()
    with pytest.raises(FileNotFoundError):      # nothing at all was written
        dataset.read_summaries(tmp_path)
    # the same asset with a fourth vertex saves, and loads back
    dataset.save_asset(_asset([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [0, 1, 3]]), directory)
    assert SceneAsset.load(directory).name == "tri" and (directory / "scene.xml").exists()


def test_an_output_path_in_the_way_is_refused_before_building(tmp_path, capsys, monkeypatch):
    """Not after the first scene's CoACD decomposition, when its asset is saved."""
    from mjsocial import dataset

    def build_split(*args, **kwargs):
        raise AssertionError("the build started")

    monkeypatch.setattr(dataset, "build_split", build_split)
    (tmp_path / "F").write_text("x")
    assert cli.main(["scenes", "build", "--split", "val", "--out", str(tmp_path / "F")]) == 2
    assert capsys.readouterr().err == f"mjsocial: error: --out {tmp_path}/F: exists and is not a directory\n"


@pytest.mark.parametrize("flag, value, bound", [("--seed", "-1", "in [0, 4294967295]"), ("--num-scenes", "0", ">= 1"),
                                               ("--episodes-per-scene", "0", ">= 1"), ("--workers", "0", ">= 1")])
def test_a_count_out_of_range_is_refused_as_the_command_line_is_parsed(tmp_path, capsys, flag, value, bound):
    """Not when the first scene's episodes are sampled, after its CoACD decomposition, nor by SplitSpec in
    words that name its field instead of the flag."""
    with pytest.raises(SystemExit):
        cli.main(["scenes", "build", "--split", "val", flag, value, "--out", str(tmp_path / "o")])
    last_line = capsys.readouterr().err.splitlines()[-1]
    assert last_line.endswith(f"argument {flag}: must be an integer {bound}, got {value}")
    assert not (tmp_path / "o").exists()


def test_a_clash_with_an_existing_split_is_found_before_any_scene_is_built(tmp_path, monkeypatch):
    """It used to be found when the episodes were written, after every scene's decomposition, with the new
    scenes already saved beside the old split's."""
    content = tmp_path / "o" / "val" / "content"
    content.mkdir(parents=True)
    (content / "val-000-medium.json.gz").write_bytes(b"")

    def must_not_build(*args, **kwargs):
        raise AssertionError("a scene was built before the clash was found")

    monkeypatch.setattr(dataset, "build_scene_asset", must_not_build)
    with pytest.raises(FileExistsError, match=r"holds episode files of other scenes \(val-000-medium.json.gz\)"):
        dataset.build_split(tmp_path / "o", dataset.SplitSpec(split="val", num_scenes=1, episodes_per_scene=1,
                                                              area_classes=("small",)))
    assert not (tmp_path / "o" / "scenes").exists()


def test_a_mesh_too_small_for_episodes_is_refused_before_any_is_decomposed(tmp_path, capsys, monkeypatch):
    """A 1.4 m closet was found unable to hold an episode only after its CoACD decomposition and the sampler's
    2000 tries (6.5 minutes), and the room before it was decomposed first."""
    import trimesh

    def box(lo, hi):
        return trimesh.creation.box(bounds=[lo, hi])

    def room(side):   # floor slab, four 0.1 m walls 2.4 m high, ceiling
        s = side
        return trimesh.util.concatenate([
            box([0, 0, -0.1], [s, s, 0]), box([0, 0, 0], [s, 0.1, 2.4]), box([0, s - 0.1, 0], [s, s, 2.4]),
            box([0, 0, 0], [0.1, s, 2.4]), box([s - 0.1, 0, 0], [s, s, 2.4]), box([0, 0, 2.4], [s, s, 2.5])])

    def decompose(*args, **kwargs):
        raise AssertionError("a scene was decomposed")

    monkeypatch.setattr(dataset, "build_scene_asset", decompose)
    big, closet = tmp_path / "room.obj", tmp_path / "closet.obj"
    room(4.0).export(big)
    room(1.4).export(closet)
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(big), str(closet), "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert (f"mesh file {closet} (measured on the mesh before its decomposition, floor at z = 0.00 m): scene "
            f"'closet': too small for episodes: its largest navigable region (0.42 m² where the robot's centre fits, "
            f"of 0.42 m² in all) has no two points more than 0.90 m apart along the floor, and an episode's start and "
            f"goal must be EpisodeParams.min_geodesic = 1.5 m apart" in err)
    assert not (tmp_path / "o").exists()


def _shipped_asset_as(monkeypatch):
    """`build_scene_asset` replaced by the shipped small apartment renamed after the scene (no CoACD); returns
    the list of scene names it was called for."""
    import dataclasses

    shipped, calls = SceneAsset.load(SHIPPED / "scenes" / "val-000-small"), []

    def build(scene, *args, **kwargs):
        calls.append(scene.name)
        return dataclasses.replace(shipped, name=scene.name)

    monkeypatch.setattr(dataset, "build_scene_asset", build)
    return calls


def test_a_build_never_replaces_an_episode_file_silently(tmp_path, capsys, monkeypatch):
    """Habitat's episodes of scene `room` in --out/val, then `scenes build --mesh room.obj` into --out: exit 0,
    the user's content file held sampled episodes and val.json.gz was rewritten (found by an audit). Now a file
    mjsocial did not write is refused before any scene is built, one it wrote with other arguments once the
    scenes are built, before anything is written; --overwrite replaces them, and a rebuild with the same
    arguments needs none."""
    import gzip
    import json

    import trimesh

    calls = _shipped_asset_as(monkeypatch)
    mesh = tmp_path / "room.obj"
    trimesh.creation.box([4.0, 3.0, 0.1]).export(mesh)
    out = tmp_path / "o"
    top, content = out / "val" / "val.json.gz", out / "val" / "content" / "room.json.gz"
    content.parent.mkdir(parents=True)
    top.write_bytes(gzip.compress(json.dumps({"episodes": []}).encode()))   # as habitat writes them
    [episode] = read_split(SHIPPED, "val")[:1]
    from mjsocial.episodes import episode_to_json

    content.write_bytes(gzip.compress(json.dumps({"episodes": [episode_to_json(episode) | {"scene_id": "room"}]})
                                      .encode()))
    users = {path: path.read_bytes() for path in (top, content)}
    build = ["scenes", "build", "--split", "val", "--mesh", str(mesh), "--episodes-per-scene", "2", "--workers", "1",
             "--out", str(out)]
    assert cli.main(build) == 2
    err = capsys.readouterr().err
    assert f"{top}, {content}: episode file(s) that `mjsocial scenes build` did not write" in err
    assert "--overwrite" in err and calls == [] and not (out / "scenes").exists()
    assert {path: path.read_bytes() for path in users} == users

    assert cli.main(build + ["--overwrite"]) == 0 and calls == ["room"]
    capsys.readouterr()
    built = content.read_bytes()
    assert built != users[content] and [e.scene_id for e in read_split(out, "val")] == ["room", "room"]
    assert cli.main(build) == 0   # the same arguments write the same bytes
    assert content.read_bytes() == built
    scene_json = (out / "scenes" / "room" / "scene.json").read_bytes()
    assert cli.main(build + ["--seed", "1"]) == 2 and calls == ["room"] * 3
    err = capsys.readouterr().err
    assert f"{content}: exist with other episodes than this build's" in err and "--overwrite" in err
    assert content.read_bytes() == built and (out / "scenes" / "room" / "scene.json").read_bytes() == scene_json
    assert cli.main(build + ["--seed", "1", "--overwrite"]) == 0 and content.read_bytes() != built


def _thin_hulls(vertices, faces, kwargs):
    """A stand-in for CoACD (minutes; this is milliseconds): each triangle of the piece thickened 2 mm either
    side along its normal, one convex hull per triangle. Exact enough for meshes made of boxes."""
    import trimesh

    hulls = []
    for tri in np.asarray(vertices, float)[np.asarray(faces)]:
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        if np.linalg.norm(normal) > 1e-12:
            hull = trimesh.convex.convex_hull(np.concatenate([tri, tri]) + np.repeat([[1.0], [-1.0]], 3, axis=0)
                                              * 0.002 * normal / np.linalg.norm(normal))
            hulls.append((np.asarray(hull.vertices, float), np.asarray(hull.faces, np.int32)))
    return hulls


def _y_up_room_glb(path):
    """A Y-up glb (as HM3D's) of one 5 x 3 m room (MuJoCo x in [0, 5], y in [0, 3], walls 0.1 m thick and 2.5 m
    high, floor top at z = 0) with a 0.8 x 1 m table at x in [3, 3.8], y in [1, 2] m, 0.75 m high."""
    import trimesh

    def box(lo, hi):   # MuJoCo Z-up corners
        return trimesh.creation.box(bounds=[lo, hi])

    mesh = trimesh.util.concatenate([
        box([0, 0, -0.1], [5, 3, 0]), box([0, 0, 0], [5, 0.1, 2.5]), box([0, 2.9, 0], [5, 3, 2.5]),
        box([0, 0, 0], [0.1, 3, 2.5]), box([4.9, 0, 0], [5, 3, 2.5]), box([3.0, 1.0, 0], [3.8, 2.0, 0.75])])
    mesh.apply_transform([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])   # Z-up -> habitat's Y-up
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path


def _habitat_episode(scene_id, start, theta, goal, geodesic, human):
    """A Social-HM3D episode as habitat-lab and Falcon write it: Habitat's Y-up frame (MuJoCo (x, y) at floor
    height h is Habitat (x, h, -y); the navmesh 5 cm above the floor), ``start_rotation`` [x, y, z, w] by
    ``theta`` about +Y (facing -Z at identity), a person walking to two waypoints."""
    import math

    def hab(xy):
        return [float(xy[0]), 0.05, float(-xy[1])]

    return {"episode_id": "0", "scene_id": scene_id, "start_position": hab(start),
            "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
            "goals": [{"position": hab(goal), "radius": None}], "shortest_paths": None, "start_room": None,
            "info": {"geodesic_distance": geodesic, "difficulty": "easy", "human_num": 1,
                     "human_0_waypoint_0_position": hab(human[0]), "human_0_waypoint_0_rotation": 0.3,
                     "human_0_waypoint_1_position": hab(human[1]), "human_0_waypoint_2_position": hab(human[2])}}


def test_habitat_episodes_on_ones_own_mesh_through_no_episodes(tmp_path, capsys, monkeypatch):
    """The README's route for a habitat-lab user with Social-HM3D episode files and HM3D meshes: the split's
    files in DIR/val, `scenes build --split val --mesh FILE --no-episodes --out DIR` (the scene only, the
    user's files untouched), `scenes info DIR`, `eval --split DIR/val`, which checks the episodes against the
    built map. There was no way but copying files over a build's by hand, and a build replaced them."""
    import gzip
    import json
    import math

    from eval import cli as eval_cli   # noqa: F401  (registers `mjsocial eval`)
    from mjsocial.asset import decompose
    from mjsocial.suite.scenes import EpisodeSource

    monkeypatch.setattr(decompose, "_run_coacd", _thin_hulls)
    scene_id = "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    mesh = _y_up_room_glb(tmp_path / "data" / "scene_datasets" / scene_id)
    out = tmp_path / "social-hm3d"
    top, content = out / "val" / "val.json.gz", out / "val" / "content" / "TEEsavR23oF.json.gz"
    content.parent.mkdir(parents=True)
    top.write_bytes(gzip.compress(json.dumps({"episodes": []}).encode()))

    def write_episode(**changes):
        spec = dict(start=(1.0, 1.5), theta=-math.pi / 2, goal=(4.4, 1.5), geodesic=4.0,
                    human=((2.0, 0.5), (4.4, 0.5), (4.4, 2.5))) | changes
        content.write_bytes(gzip.compress(json.dumps({"episodes": [_habitat_episode(scene_id, **spec)]}).encode()))

    write_episode()
    users = {path: path.read_bytes() for path in (top, content)}
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), "--no-episodes", "--workers", "1",
                     "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote 1 scene(s) to {out / 'scenes'} and no episodes" in printed
    assert f"`mjsocial eval --split {out / 'val'}`" in printed
    # the build checks the episodes there against the scene it built (they were first checked by eval)
    assert "checked its 1 episode(s) in these scenes against their maps: they fit" in printed
    assert {path: path.read_bytes() for path in users} == users   # untouched
    assert cli.main(["scenes", "info", str(out)]) == 0 and "TEEsavR23oF" in capsys.readouterr().out
    asset = SceneAsset.load(out / "scenes" / "TEEsavR23oF")
    assert abs(asset.floor_height) < 0.01   # read Y-up: the floor slab's top at y = 0
    # 4.0 m in the file: the detour by hand, around the table grown by the robot's 0.25 m (corners (2.75, 0.75)
    # and (4.05, 0.75) m): 1.90 + 1.30 + 0.83 m, as habitat's navmesh would measure it; the map's agrees
    geodesic = asset.navmap.geodesic_distance(np.array([1.0, 1.5]), np.array([4.4, 1.5]), search="astar")
    assert abs(geodesic - 4.03) < 0.05

    [episode] = EpisodeSource(out, "val").episodes
    assert episode.scene_id == scene_id and episode.info == {"difficulty": "easy"}
    np.testing.assert_allclose(episode.start_position, [1.0, 1.5, 0.05])
    assert abs(episode.start_yaw) < 1e-12   # theta = -pi/2 about habitat's +Y: facing MuJoCo +x, the goal
    np.testing.assert_allclose(episode.humans[0].waypoints[:, :2], [[4.4, 0.5], [4.4, 2.5]])
    run = ["eval", "--policy", "forward", "--split", str(out / "val"), "--max-steps", "3", "--out"]
    assert cli.main(run + [str(tmp_path / "eval")]) == 0
    [row] = json.loads((tmp_path / "eval" / "episodes.json").read_text())
    assert (row["scene_id"], row["episode_id"]) == (scene_id, "0")
    capsys.readouterr()

    # the episodes are checked against the built map: a start on the table, a length made on another map
    for changes, field in (({"start": (3.4, 1.5)}, "start_position"), ({"geodesic": 9.0}, "info.geodesic_distance")):
        write_episode(**changes)
        assert cli.main(run + [str(tmp_path / "refused")]) == 2
        err = capsys.readouterr().err
        assert f"{content}: episode '0' (#0): field '{field}'" in err, err

    # and at the build: the scene is saved, the episode that does not fit it named (exit 2)
    (out / "scenes" / "TEEsavR23oF" / "scene.json").unlink()
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), "--no-episodes", "--workers", "1",
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"the scenes are built and saved, but the episodes of {out / 'val'} do not fit them: {content}: " \
           f"episode '0' (#0): field 'info.geodesic_distance'" in err, err
    assert (out / "scenes" / "TEEsavR23oF" / "scene.json").is_file()

    # a build with episodes would have replaced the user's files: refused before any scene is built
    monkeypatch.setattr(dataset, "build_scene_asset", lambda *a, **k: pytest.fail("a scene was built"))
    users = {path: path.read_bytes() for path in (top, content)}
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{top}, {content}: episode file(s) that `mjsocial scenes build` did not write" in err
    assert "--no-episodes" in err and {path: path.read_bytes() for path in users} == users
    # and scenes/ is shared: the scene of val's episodes is not rebuilt for another split, episodes or not
    assert cli.main(["scenes", "build", "--split", "test", "--mesh", str(mesh), "--no-episodes", "--out",
                     str(out)]) == 2
    assert "split 'val' has episodes in scene(s) TEEsavR23oF" in capsys.readouterr().err
    assert cli.main(["scenes", "build", "--split", "val", "--mesh", str(mesh), "--no-episodes",
                     "--episodes-per-scene", "3", "--out", str(out)]) == 2
    assert "--episodes-per-scene 3 and --no-episodes: give one of them" in capsys.readouterr().err
