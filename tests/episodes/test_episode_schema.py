"""Social-HM3D episode files: round trips, the Y-up frame, and an error for each kind of bad input."""

import copy
import gzip
import json
import math
import re

import numpy as np
import pytest

from mjsocial.episodes import (
    Episode,
    EpisodeFormatError,
    HumanSpec,
    from_habitat,
    read_episode_file,
    read_split,
    resolve_scene,
    rotation_to_yaw,
    sample_episodes,
    to_habitat,
    validate_episodes,
    write_episode_file,
    write_split,
    yaw_to_rotation,
)


def _angle_diff(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def _raw_episode():
    """One episode as a Social-HM3D file holds it (Habitat frame), on the `two_rooms` map at floor 0."""
    return {
        "episode_id": "7",
        "scene_id": "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb",
        "start_position": [1.0, 0.0, -1.0],
        "start_rotation": [0.0, 0.0, 0.0, 1.0],
        "goals": [{"position": [6.0, 0.0, -2.0], "radius": 0.2}],
        "shortest_paths": None,
        "info": {
            "geodesic_distance": 5.2,
            "human_num": 1,
            "human_0_waypoint_0_position": [2.0, 0.0, -3.0],
            "human_0_waypoint_0_rotation": 0.5,
            "human_0_waypoint_1_position": [6.0, 0.0, -3.0],
            "human_0_waypoint_2_position": [3.0, 0.0, -1.0],
            "difficulty": "easy",
        },
    }


def _write_raw(path, episodes):
    path.write_bytes(gzip.compress(json.dumps({"episodes": episodes}).encode()))
    return path


# ------------------------------------------------------------------------------------------------
# Frames
def test_positions_map_y_up_to_z_up():
    np.testing.assert_array_equal(to_habitat([1.0, 2.0, 3.0]), [1.0, 3.0, -2.0])
    np.testing.assert_array_equal(from_habitat([1.0, 3.0, -2.0]), [1.0, 2.0, 3.0])
    p = np.random.default_rng(0).normal(size=(10, 3))
    np.testing.assert_array_equal(from_habitat(to_habitat(p)), p)


def _habitat_agent_forward(q):
    """Habitat's -Z (a habitat-sim agent's forward) rotated by the quaternion [x, y, z, w], as MuJoCo x, y."""
    x, y, z, w = q
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return from_habitat(rot @ [0.0, 0.0, -1.0])


def test_yaw_maps_to_habitat_start_rotation():
    # Yaw 0 faces MuJoCo +x = Habitat +x: a habitat-sim agent (facing -Z) turned by -90 deg about +Y.
    np.testing.assert_allclose(yaw_to_rotation(0.0), [0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)])
    # Identity faces Habitat -Z = MuJoCo +y: yaw pi/2.
    assert _angle_diff(rotation_to_yaw([0.0, 0.0, 0.0, 1.0]), math.pi / 2) < 1e-12
    for yaw in np.random.default_rng(1).uniform(-math.pi, math.pi, 20):
        forward = _habitat_agent_forward(yaw_to_rotation(yaw))
        np.testing.assert_allclose(forward, [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)


def test_yaw_round_trip_at_random_yaws():
    for yaw in np.random.default_rng(2).uniform(-3 * math.pi, 3 * math.pi, 2000):
        q = yaw_to_rotation(yaw)
        back = rotation_to_yaw(q)
        assert -math.pi <= back <= math.pi and _angle_diff(back, yaw) < 1e-12
        assert yaw_to_rotation(back) == q  # a read yaw writes the same quaternion


# ------------------------------------------------------------------------------------------------
# Round trips
def test_read_social_hm3d_episode(tmp_path):
    [ep] = read_episode_file(_write_raw(tmp_path / "s.json.gz", [_raw_episode()]))
    np.testing.assert_array_equal(ep.start_position, [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(ep.goal_position, [6.0, 2.0, 0.0])
    assert _angle_diff(ep.start_yaw, math.pi / 2) < 1e-12 and ep.goal_radius == 0.2
    assert ep.geodesic_distance == 5.2 and ep.num_humans == 1
    human = ep.humans[0]
    np.testing.assert_array_equal(human.start_position, [2.0, 3.0, 0.0])
    np.testing.assert_array_equal(human.waypoints, [[6.0, 3.0, 0.0], [3.0, 1.0, 0.0]])
    assert human.start_yaw == 0.5
    assert ep.info == {"difficulty": "easy"} and ep.extra == {"shortest_paths": None}


def test_split_round_trip_is_equal_and_byte_identical(tmp_path, two_rooms):
    episodes = sample_episodes(two_rooms, "two_rooms", "medium", 5, seed=3, floor_height=0.0)
    episodes[0].info["note"] = {"kept": [1, 2]}
    episodes[1].extra["shortest_paths"] = None
    write_split(tmp_path / "a", "val", {"two_rooms": episodes})
    read = read_split(tmp_path / "a", "val")
    assert len(read) == len(episodes)
    for a, b in zip(episodes, read):
        assert _angle_diff(a.start_yaw, b.start_yaw) < 1e-12
        b_same_yaw = copy.copy(b)
        b_same_yaw.start_yaw = a.start_yaw
        assert a == b_same_yaw
    write_split(tmp_path / "b", "val", {"two_rooms": read})
    for name in ("val/val.json.gz", "val/content/two_rooms.json.gz"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert read_split(tmp_path / "b", "val") == read
    with gzip.open(tmp_path / "a/val/val.json.gz") as f:
        assert json.load(f) == {"episodes": []}


def test_plain_pointnav_episode_has_no_people(tmp_path):
    raw = _raw_episode()
    raw["info"] = {"geodesic_distance": 5.2}
    [ep] = read_episode_file(_write_raw(tmp_path / "p.json.gz", [raw]))
    assert ep.humans == [] and ep.info == {}


def test_writer_refuses_info_it_would_overwrite(tmp_path):
    ep = read_episode_file(_write_raw(tmp_path / "s.json.gz", [_raw_episode()]))[0]
    ep.info["human_0_waypoint_3_position"] = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="human_0_waypoint_3_position"):
        write_episode_file(tmp_path / "out.json.gz", [ep])


def test_write_split_refuses_other_scenes_files(tmp_path, two_rooms):
    episodes = sample_episodes(two_rooms, "two_rooms", "small", 1, seed=0, floor_height=0.0)
    write_split(tmp_path, "train", {"old_scene": episodes})
    with pytest.raises(FileExistsError, match="old_scene.json.gz"):
        write_split(tmp_path, "train", {"two_rooms": episodes})


def test_write_split_never_replaces_an_episode_file_silently(tmp_path, two_rooms):
    """`scenes build --mesh` into a directory holding habitat's episodes of that scene replaced them with
    sampled ones, exit 0 (found by an audit). A file mjsocial cannot have written is refused as the target is
    checked; one it may have written, when its bytes would change; the same episodes again go ahead."""
    from mjsocial.episodes.schema import check_split_target, could_be_built

    episodes = sample_episodes(two_rooms, "two_rooms", "medium", 2, seed=3, floor_height=0.0)
    split = write_split(tmp_path / "ours", "val", {"two_rooms": episodes})
    top, content = split / "val.json.gz", split / "content" / "two_rooms.json.gz"
    assert could_be_built(top) and could_be_built(content, "two_rooms")
    before = content.read_bytes()
    write_split(tmp_path / "ours", "val", {"two_rooms": episodes})   # byte-identical: no --overwrite needed
    assert content.read_bytes() == before
    other = sample_episodes(two_rooms, "two_rooms", "medium", 2, seed=4, floor_height=0.0)
    with pytest.raises(FileExistsError, match=rf"{content}: exist with other episodes than split 'val' would "
                                              rf"write; nothing was written.*--overwrite"):
        write_split(tmp_path / "ours", "val", {"two_rooms": other})
    assert content.read_bytes() == before
    write_split(tmp_path / "ours", "val", {"two_rooms": other}, overwrite=True)
    assert content.read_bytes() != before and read_split(tmp_path / "ours", "val") == read_episode_file(content)

    # habitat's layout (gzip.open names the file and stamps a time; json.dumps spaces its separators)
    habitat = tmp_path / "habitat" / "val"
    (habitat / "content").mkdir(parents=True)
    _write_raw(habitat / "val.json.gz", [])
    raw = _raw_episode() | {"scene_id": "two_rooms"}
    _write_raw(habitat / "content" / "two_rooms.json.gz", [raw])
    files = {path: path.read_bytes() for path in habitat.rglob("*.json.gz")}
    assert not could_be_built(habitat / "val.json.gz") and not could_be_built(habitat / "content/two_rooms.json.gz",
                                                                              "two_rooms")
    for refuse in (lambda: check_split_target(tmp_path / "habitat", "val", ["two_rooms"]),
                   lambda: write_split(tmp_path / "habitat", "val", {"two_rooms": episodes})):
        with pytest.raises(FileExistsError, match=rf"{habitat / 'val.json.gz'}, {habitat / 'content/two_rooms.json.gz'}"
                                                  rf": episode file\(s\) that `mjsocial scenes build` did not write"):
            refuse()
    assert {path: path.read_bytes() for path in habitat.rglob("*.json.gz")} == files
    # mjsocial's byte layout, but habitat's scene id (a path): a build names the content file's own scene
    converted = tmp_path / "converted.json.gz"
    write_episode_file(converted, read_episode_file(_write_raw(tmp_path / "raw.json.gz", [_raw_episode()])))
    assert not could_be_built(converted, "TEEsavR23oF")
    assert could_be_built(converted, "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb")
    (habitat / "content" / "broken.json.gz").write_bytes(b"not gzip")
    assert not could_be_built(habitat / "content" / "broken.json.gz", "broken")


# ------------------------------------------------------------------------------------------------
# Bad files: each error names the file, the episode and the field
def _edit(fn):
    raw = _raw_episode()
    fn(raw)
    return raw


BAD_EPISODES = {
    "missing goals": (_edit(lambda r: r.pop("goals")), "goals", "missing"),
    "2-element start": (_edit(lambda r: r.update(start_position=[1.0, 0.0])), "start_position", "[x, y, z]"),
    "NaN goal": (_edit(lambda r: r["goals"][0].update(position=[float("nan"), 0.0, 0.0])),
                 "goals[0].position", "not finite"),
    "tilted rotation": (_edit(lambda r: r.update(start_rotation=[0.3, 0.0, 0.0, 0.954])), "start_rotation", "tilts"),
    "not unit rotation": (_edit(lambda r: r.update(start_rotation=[0.0, 0.0, 0.0, 2.0])), "start_rotation", "unit"),
    # a yaw of 60 deg written [w, x, y, z]: it said only that it tilts the up axis by 115 deg
    "rotation in the order w, x, y, z": (_edit(lambda r: r.update(start_rotation=[0.866, 0.0, 0.5, 0.0])),
                                         "start_rotation", "in the order [w, x, y, z]: habitat writes [x, y, z, w]"),
    # its people were dropped without a word
    "people without human_num": (_edit(lambda r: r["info"].pop("human_num")), "info.human_num",
                                 "missing, but info holds people's fields (human_0_waypoint_0_position, ...)"),
    "missing geodesic": (_edit(lambda r: r["info"].pop("geodesic_distance")), "info.geodesic_distance", "missing"),
    "human_num text": (_edit(lambda r: r["info"].update(human_num="1")), "info.human_num", "integer"),
    "missing human rotation": (_edit(lambda r: r["info"].pop("human_0_waypoint_0_rotation")),
                               "info.human_0_waypoint_0_rotation", "missing"),
    "one waypoint": (_edit(lambda r: r["info"].pop("human_0_waypoint_2_position")),
                     "info.human_0_waypoint_2_position", "missing"),
    "waypoint gap": (_edit(lambda r: r["info"].update(human_0_waypoint_4_position=[0.0, 0.0, 0.0])),
                     "info.human_0_waypoint_4_position", "without gaps"),
    "zero geodesic": (_edit(lambda r: r["info"].update(geodesic_distance=0.0)), "info.geodesic_distance", "> 0 m"),
    # JSON integers have no range: these are past float's and would raise a bare OverflowError
    "400-digit start": (_edit(lambda r: r.update(start_position=[10**400, 0.0, 0.0])), "start_position", "not finite"),
    "400-digit geodesic": (_edit(lambda r: r["info"].update(geodesic_distance=10**400)),
                           "info.geodesic_distance", "not finite"),
    "400-digit rotation": (_edit(lambda r: r.update(start_rotation=[0, 0, 0, 10**400])), "start_rotation",
                           "not finite"),
}


@pytest.mark.parametrize("case", sorted(BAD_EPISODES))
def test_bad_episode_names_file_episode_and_field(tmp_path, case):
    raw, field, problem = BAD_EPISODES[case]
    path = _write_raw(tmp_path / "bad.json.gz", [_raw_episode(), raw])
    with pytest.raises(EpisodeFormatError) as e:
        read_episode_file(path)
    message = str(e.value)
    assert str(path) in message and "episode '7' (#1)" in message
    assert f"field '{field}'" in message and problem in message


def test_fields_habitat_readers_ignore_are_carried_and_non_finite_ones_refused_when_written(tmp_path):
    """A person's fields past human_num (Falcon reads people 0..human_num-1; generators that retry with
    fewer people leave them) and NaN/Infinity (habitat's encoder writes them) load and are kept; writing
    them back refuses only what strict JSON cannot hold, naming the episode and the field."""
    raw = _raw_episode()
    raw["info"]["human_3_waypoint_0_position"] = [0.0, 0.0, 0.0]
    raw["info"]["euclidean_distance"] = float("nan")
    raw["shortest_paths"] = [[float("inf")]]
    [episode] = read_episode_file(_write_raw(tmp_path / "carried.json.gz", [raw]))
    assert episode.num_humans == 1 and episode.info["human_3_waypoint_0_position"] == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"episode '7' of .*: field 'info.euclidean_distance' is nan, which strict"):
        write_episode_file(tmp_path / "out.json.gz", [episode])
    del episode.info["euclidean_distance"]
    with pytest.raises(ValueError, match=r"field 'shortest_paths\[0\]\[0\]' is inf"):
        write_episode_file(tmp_path / "out.json.gz", [episode])
    episode.extra["shortest_paths"] = [[1.5]]
    episode.info["set_in_python"] = (1.0, float("-inf"))   # a tuple, not only JSON's lists
    with pytest.raises(ValueError, match=r"field 'info.set_in_python\[1\]' is -inf"):
        write_episode_file(tmp_path / "out.json.gz", [episode])
    del episode.info["set_in_python"]
    [again] = read_episode_file(write_episode_file(tmp_path / "out.json.gz", [episode]))
    assert again.info["human_3_waypoint_0_position"] == [0.0, 0.0, 0.0] and again.num_humans == 1


def test_episode_without_id_is_named_by_index(tmp_path):
    path = _write_raw(tmp_path / "bad.json.gz", [_edit(lambda r: r.pop("episode_id"))])
    with pytest.raises(EpisodeFormatError, match=r"bad.json.gz: episode #0: field 'episode_id': missing"):
        read_episode_file(path)


def test_truncated_gzip_and_bad_json(tmp_path):
    good = gzip.compress(json.dumps({"episodes": [_raw_episode()]}).encode())
    (tmp_path / "cut.json.gz").write_bytes(good[: len(good) // 2])
    with pytest.raises(EpisodeFormatError, match=r"cut.json.gz: not a readable gzip file"):
        read_episode_file(tmp_path / "cut.json.gz")
    (tmp_path / "text.json.gz").write_bytes(gzip.compress(b'{"episodes": [}'))
    with pytest.raises(EpisodeFormatError, match=r"text.json.gz: not valid JSON"):
        read_episode_file(tmp_path / "text.json.gz")
    (tmp_path / "digits.json.gz").write_bytes(gzip.compress(b'{"episodes": [' + b"1" * 5000 + b"]}"))
    with pytest.raises(EpisodeFormatError, match=r"digits.json.gz: not valid JSON .*4300"):  # Python's int limit
        read_episode_file(tmp_path / "digits.json.gz")
    (tmp_path / "list.json.gz").write_bytes(gzip.compress(b"[]"))
    with pytest.raises(EpisodeFormatError, match=r"list.json.gz: field 'episodes'"):
        read_episode_file(tmp_path / "list.json.gz")
    with pytest.raises(FileNotFoundError, match=r"val.json.gz"):
        read_split(tmp_path, "val")


def test_a_key_given_twice_is_refused(tmp_path):
    # json.loads keeps the last of two values silently: the first start position would be lost unseen
    text = json.dumps({"episodes": [_raw_episode()]})
    twice = text.replace('"start_position":', '"start_position": [9.0, 0.0, 9.0], "start_position":', 1)
    assert twice != text
    (tmp_path / "twice.json.gz").write_bytes(gzip.compress(twice.encode()))
    with pytest.raises(EpisodeFormatError, match=r"twice.json.gz: not valid JSON \(key 'start_position' appears "
                                                 r"twice in one object \(\[9.0, 0.0, 9.0\], then"):
        read_episode_file(tmp_path / "twice.json.gz")
    (tmp_path / "once.json.gz").write_bytes(gzip.compress(text.encode()))
    assert len(read_episode_file(tmp_path / "once.json.gz")) == 1


def test_split_reads_its_top_file_and_content_and_refuses_a_pair_twice(tmp_path):
    (tmp_path / "val" / "content").mkdir(parents=True)
    top, other = _raw_episode(), _edit(lambda r: r.update(episode_id="8"))
    _write_raw(tmp_path / "val" / "val.json.gz", [top])
    _write_raw(tmp_path / "val" / "content" / "TEEsavR23oF.json.gz", [other])
    assert [e.episode_id for e in read_split(tmp_path, "val")] == ["7", "8"]
    again = _write_raw(tmp_path / "val" / "content" / "TEEsavR23oF.json.gz", [other, _raw_episode()])
    with pytest.raises(EpisodeFormatError, match=rf"{again}: episode #1: \(scene_id, episode_id\) "
                                                 rf"\('hm3d/.*basis.glb', '7'\) is already taken by episode #0 of "):
        read_split(tmp_path, "val")
    other_scene = _edit(lambda r: r.update(scene_id="hm3d/val/00801-X/X.basis.glb"))    # same id, other scene
    _write_raw(tmp_path / "val" / "content" / "TEEsavR23oF.json.gz", [other, other_scene])
    assert len(read_split(tmp_path, "val")) == 3


# ------------------------------------------------------------------------------------------------
# Validation against the scene
def _episode(**changes):
    base = dict(episode_id="e0", scene_id="two_rooms", start_position=[1.0, 1.0, 0.0], start_yaw=0.0,
                goal_position=[6.0, 2.0, 0.0], goal_radius=0.2, geodesic_distance=5.2,
                humans=[HumanSpec([2.0, 3.0, 0.0], 0.0, [[6.0, 3.0, 0.0], [3.0, 1.0, 0.0]])])
    base.update(changes)
    return Episode(**base)


@pytest.mark.parametrize("field, value", [("goal_radius", "0.2"), ("goal_radius", True), ("goal_radius", -0.1),
                                          ("geodesic_distance", 10 ** 400), ("geodesic_distance", float("nan")),
                                          ("start_yaw", 10 ** 400), ("start_yaw", np.bool_(True))])
def test_episode_fields_of_the_wrong_kind_are_named(field, value):
    """Strings, flags and integers past float's range are refused by name, not converted or overflowed."""
    with pytest.raises(ValueError, match=rf"Episode\.{field} must be a finite number"):
        _episode(**{field: value})
    assert _episode(goal_radius=np.float32(0.5), geodesic_distance=np.int64(6)).geodesic_distance == 6.0


def test_valid_episode_passes(two_rooms):
    validate_episodes([_episode()], two_rooms, 0.0, "val.json.gz")


def test_off_map_waypoint_names_source_episode_field_and_both_frames(two_rooms):
    bad = _episode(humans=[HumanSpec([2.0, 3.0, 0.0], 0.0, [[6.0, 3.0, 0.0], [4.1, 1.0, 0.0]])])  # in the wall
    with pytest.raises(EpisodeFormatError) as e:
        validate_episodes([_episode(), bad], two_rooms, 0.0, "content/two_rooms.json.gz")
    message = str(e.value)
    assert message.startswith("content/two_rooms.json.gz: episode 'e0' (#1): field 'info.human_0_waypoint_2_position'")
    assert "[4.1, 1.0, 0.0] m (MuJoCo x, y, z) = [4.1, 0.0, -1.0] (Habitat x, y, z)" in message
    assert "not on the navigable map (blocked: no free floor there (an obstacle, or no floor))" in message
    with pytest.raises(EpisodeFormatError, match=r"field 'goals\[0\].position'.*outside the map"):
        validate_episodes([_episode(goal_position=[20.0, 2.0, 0.0])], two_rooms, 0.0, "x")


def test_a_point_on_free_floor_too_close_to_a_wall_is_told_apart_from_one_in_an_obstacle(two_rooms):
    """Both said only "blocked": a habitat start 0.2 m from a wall (its navmesh's agent may be thinner) could
    not be told from one inside a table."""
    near_wall = _episode(start_position=[0.3, 1.0, 0.0], humans=[])   # the room's floor begins at x = 0.1 m
    with pytest.raises(EpisodeFormatError) as e:
        validate_episodes([near_wall], two_rooms, 0.0, "x")
    assert re.search(r"field 'start_position': .* is not on the navigable map \(blocked: free floor 0\.20 m from the "
                     r"nearest blocked cell, where the robot's centre needs 0\.25 m, its radius \(cells of 0\.05 m, "
                     r"distances between cell centres\); the nearest navigable point is \[0\.375, 1\.025\] m, "
                     r"0\.08 m away\)$", str(e.value)), str(e.value)


def test_every_episode_that_does_not_fit_is_named_at_once(two_rooms):
    """Validation stopped at the first bad episode: a split with many was fixed one episode per run."""
    bad = [_episode(episode_id=str(k), humans=[], geodesic_distance=9.0) for k in range(12)]
    with pytest.raises(EpisodeFormatError) as e:
        validate_episodes([_episode(humans=[])] + bad, two_rooms, 0.0, "x")
    lines = str(e.value).splitlines()
    assert lines[0] == "x: 12 of 13 episodes do not fit their scene:"
    assert [line.split(":")[1] for line in lines[1:11]] == [f" episode '{k}' (#{k + 1})" for k in range(10)]
    assert all("field 'info.geodesic_distance': 9.0 m" in line for line in lines[1:11])
    assert lines[11] == "  ... and 2 more"


@pytest.mark.parametrize("changes", [dict(geodesic_distance=1000.0),
                                     dict(goal_position=[1.0, 1.0, 0.0])])   # the goal on the start, 5.2 m claimed
def test_a_geodesic_distance_the_map_disagrees_with_is_refused(two_rooms, changes):
    """SPL divides by it: 0.01 m where the map has 5.2 m made the oracle's SPL 0.002, without a word."""
    with pytest.raises(EpisodeFormatError, match=r"x: episode 'e0' \(#0\): field 'info.geodesic_distance': .* m, "
                                                 r"where the scene map's shortest path from start_position to "
                                                 r"goals\[0\].position is \d+.\d{3} m \(straight line"):
        validate_episodes([_episode(humans=[], **changes)], two_rooms, 0.0, "x")
    shortest = two_rooms.geodesic_distance([1.0, 1.0], [6.0, 2.0])
    for near in (math.hypot(5.0, 1.0), shortest * 1.1 + 0.09):   # the straight line; just within the tolerance
        validate_episodes([_episode(humans=[], geodesic_distance=near)], two_rooms, 0.0, "x")


@pytest.mark.parametrize("claimed", [5.0, 0.01])   # the straight line is 5.099 m
def test_a_geodesic_distance_under_the_straight_line_says_so(two_rooms, claimed):
    """It got the map-disagreement message, which did not say which rule it broke (0.01 m where the map has
    5.2 m made the oracle's SPL 0.002, without a word)."""
    with pytest.raises(EpisodeFormatError, match=rf"x: episode 'e0' \(#0\): field 'info.geodesic_distance': {claimed} "
                                                 r"m, shorter than the straight line from start_position to "
                                                 r"goals\[0\].position \(5.099 m\), which no path is"):
        validate_episodes([_episode(humans=[], geodesic_distance=claimed)], two_rooms, 0.0, "x")


def test_person_starting_on_the_robot_is_refused(two_rooms):
    """Centres 0.5 m apart (contact below 0.55 m): the first step would end the episode in a collision."""
    on_robot = HumanSpec([1.5, 1.0, 0.0], 0.0, [[6.0, 3.0, 0.0], [3.0, 1.0, 0.0]])
    with pytest.raises(EpisodeFormatError, match=r"field 'info.human_0_waypoint_0_position'.* is 0.500 m from "
                                                 r"start_position.*starts? touching the robot"):
        validate_episodes([_episode(humans=[on_robot])], two_rooms, 0.0, "x")
    near = HumanSpec([1.56, 1.0, 0.0], 0.0, [[6.0, 3.0, 0.0], [3.0, 1.0, 0.0]])
    validate_episodes([_episode(humans=[near])], two_rooms, 0.0, "x")


def test_people_starting_inside_each_other_are_refused(two_rooms):
    """Two people on one spot passed validation (ORCA then pushed them apart); the sampler keeps them 0.6 m
    apart, the capsules' contact distance."""
    def person(x):
        return HumanSpec([x, 3.0, 0.0], 0.0, [[6.0, 3.0, 0.0], [3.0, 1.0, 0.0]])

    with pytest.raises(EpisodeFormatError, match=r"field 'info.human_1_waypoint_0_position'.* is 0.000 m from "
                                                 r"human 0's start .*start inside each other"):
        validate_episodes([_episode(humans=[person(2.5), person(2.5)])], two_rooms, 0.0, "x")
    with pytest.raises(EpisodeFormatError, match=r"human_2_waypoint_0_position'.* is 0.590 m from human 0's"):
        validate_episodes([_episode(humans=[person(2.0), person(3.5), person(2.59)])], two_rooms, 0.0, "x")
    validate_episodes([_episode(humans=[person(2.5), person(3.1)])], two_rooms, 0.0, "x")


def test_position_on_another_storey_is_refused(two_rooms):
    with pytest.raises(EpisodeFormatError, match=r"field 'start_position'.*\+2.000 m off the floor"):
        validate_episodes([_episode(start_position=[1.0, 1.0, 2.0])], two_rooms, 0.0, "x")


def test_goal_on_another_component_is_refused(islands):
    with pytest.raises(EpisodeFormatError, match=r"field 'goals\[0\].position'.*not reachable from the start"):
        validate_episodes([_episode(goal_position=[8.0, 1.0, 0.0], humans=[])], islands, 0.0, "x")
    stray = HumanSpec([2.0, 3.0, 0.0], 0.0, [[5.0, 3.0, 0.0], [8.0, 1.0, 0.0]])
    with pytest.raises(EpisodeFormatError, match=r"'info.human_0_waypoint_2_position'.*not reachable from human 0"):
        validate_episodes([_episode(goal_position=[5.0, 2.0, 0.0], humans=[stray])], islands, 0.0, "x")


# ------------------------------------------------------------------------------------------------
# Scenes
def test_resolve_scene(tmp_path):
    (tmp_path / "apartment_3").mkdir()
    (tmp_path / "apartment_3" / "scene.json").write_text("{}")
    mesh = tmp_path / "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    mesh.parent.mkdir(parents=True)
    mesh.write_bytes(b"")
    assert resolve_scene("apartment_3", tmp_path) == tmp_path / "apartment_3"
    assert resolve_scene("data/scene_datasets/hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", tmp_path) == mesh
    with pytest.raises(FileNotFoundError) as e:
        resolve_scene("hm3d/val/00801-HaxA7YrQdEC/HaxA7YrQdEC.basis.glb", tmp_path)
    assert "'hm3d/val/00801-HaxA7YrQdEC/HaxA7YrQdEC.basis.glb'" in str(e.value) and str(tmp_path) in str(e.value)
