"""Videos: the top-down map's geometry and colours, frame composition, video files and the CLI."""

import json
import math
import os
import pathlib
import types
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from dm_env import specs  # noqa: E402

from eval import video_cli  # noqa: E402
from mjsocial import cli as mjsocial_cli  # noqa: E402
from mjsocial import constants  # noqa: E402
from mjsocial import video  # noqa: E402
from mjsocial.asset.navmap import NavMap  # noqa: E402
from mjsocial.robot.actions import DiscreteAction  # noqa: E402


@pytest.fixture
def navmap():
    """3 m (x) by 2 m (y) at 5 cm; a blocked 0.5 m square in the top-left corner (x < 0.5, y > 1.5)."""
    free = np.ones((40, 60), bool)
    free[30:, :10] = False
    return NavMap(free=free, origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)


def colour_at(image, pixel):
    x, y = (int(v) for v in pixel)
    return tuple(int(c) for c in image[y, x])


def colours_near(image, pixel):
    """The colours within one pixel of ``pixel`` (for 1-2 px lines, whose exact pixels depend on rounding)."""
    x, y = (int(v) for v in pixel)
    return {tuple(int(c) for c in rgb) for rgb in image[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)}


def test_topdown_map_shape_and_north_up_shading(navmap):
    image = video.topdown_map(navmap, np.zeros((0, 3)), size=(120, 80))
    assert image.shape == (80, 120, 3) and image.dtype == np.uint8
    view = video.MapView(navmap, (120, 80))
    assert view.pixels_per_metre == pytest.approx(40.0)
    np.testing.assert_allclose(view.world_to_pixel([1.0, 0.5]), [40.0, 60.0])  # +y up: row from the top
    assert colour_at(image, view.world_to_pixel([0.25, 1.75])) == video.BLOCKED      # the blocked square
    assert colour_at(image, view.world_to_pixel([1.5, 1.0])) == video.NAVIGABLE      # open floor
    assert colour_at(image, view.world_to_pixel([0.6, 1.75])) == video.MARGIN        # free, < robot radius
    assert colour_at(image, view.world_to_pixel([2.99, 0.01])) == video.MARGIN       # the map's edge


def test_topdown_map_letterboxes_and_centres(navmap):
    view = video.MapView(navmap, (200, 80))
    np.testing.assert_allclose(view.world_to_pixel([0.0, 2.0]), [40.0, 0.0])  # (x min, y max) corner
    assert colour_at(view.background, (10, 40)) == video.BACKGROUND
    assert colour_at(view.background, (190, 40)) == video.BACKGROUND


def test_topdown_map_draws_robot_people_and_goal_where_they_are(navmap):
    robot = np.array([[0.6, 0.4, 0.0], [1.0, 0.5, 0.0]])                # x, y m, yaw 0 (facing +x)
    person = np.array([[2.0, 1.0], [2.0, 1.5]])
    colours = [(200, 0, 200)]
    image = video.topdown_map(navmap, robot, [person], goal=(2.5, 0.5), size=(120, 80), human_colours=colours,
                              success_radius=0.4)
    view = video.MapView(navmap, (120, 80))
    centre = view.world_to_pixel(robot[-1, :2])
    assert colour_at(image, centre + (-5, 0)) == video.ROBOT                        # disc, 0.25 m = 10 px
    assert colour_at(image, centre + (7, 0)) == video.HEADING                       # tick toward +x
    assert colour_at(image, centre + (-7, 0)) == video.ROBOT
    assert video.ROBOT_TRAIL in colours_near(image, view.world_to_pixel([0.7, 0.425]))  # a quarter along the path
    assert colour_at(image, view.world_to_pixel(person[-1]) + (0, 10)) == colours[0]  # 0.3 m = 12 px disc
    trail = tuple((c + 255) // 2 for c in colours[0])
    assert trail in colours_near(image, view.world_to_pixel([2.0, 1.1]))
    assert colour_at(image, view.world_to_pixel([2.5, 0.5])) == video.GOAL
    assert video.GOAL in colours_near(image, view.world_to_pixel([2.5 + 0.4, 0.5]))  # success circle
    assert colour_at(image, view.world_to_pixel([2.5, 0.5 + 0.25])) == video.NAVIGABLE  # inside the circle


def test_topdown_map_rejects_bad_trajectories(navmap):
    with pytest.raises(ValueError, match="robot_trajectory"):
        video.topdown_map(navmap, np.zeros((3, 4)), size=(60, 40))
    with pytest.raises(ValueError, match="map size"):
        video.MapView(navmap, (0, 40))


def test_text_stays_inside_its_box():
    image = np.zeros((20, 60, 3), np.uint8)
    video.draw_text(image, "Step 12", 2, 3, scale=2)
    w, h = video.text_size("Step 12", 2)
    ys, xs = np.nonzero(image.any(axis=-1))
    assert len(xs) > 0 and xs.min() >= 2 and xs.max() < 2 + w and ys.min() >= 3 and ys.max() < 3 + h


def test_signal_strip_bars_and_errors():
    strip = video.SignalStrip(["risk", "v"], 200, 50, ranges={"v": (-1.0, 1.0)})
    image = strip.draw({"risk": [0.0, 1.0, 2.0], "v": -0.5}, step=0)
    assert image.shape == (50, 200, 3)
    risk = image[16:, :100]
    assert (risk == video.HUMAN_COLOURS[1]).all(axis=-1).any()   # element 1 in person 1's colour
    assert (risk == video.OUT_OF_RANGE).all(axis=-1).any()       # 2.0 is beyond (0, 1): shown red
    # What a policy may report without a video is drawn, or warned of, never an error: a recording once
    # aborted a whole evaluation over a per-person vector that changed length, an infinite time to
    # collision, or a signal that began after the first step.
    fewer = strip.draw({"risk": [0.5]}, step=1)[16:, :100]          # one person fewer: one bar
    assert (fewer == video.HUMAN_COLOURS[0]).all(axis=-1).any() and not (fewer == video.HUMAN_COLOURS[1]).all(-1).any()
    endless = strip.draw({"risk": [np.inf, np.nan], "v": -np.inf}, step=2)
    assert (endless[16:, :100] == video.OUT_OF_RANGE).all(axis=-1).any()   # inf: to the edge, red
    assert (endless[16:, 100:] == video.OUT_OF_RANGE).all(axis=-1).any()
    with pytest.warns(UserWarning, match=r"step 3: policy signals \['other'\] are not drawn"):
        strip.draw({"other": 1.0}, step=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        strip.draw({"other": 1.0}, step=4)   # warned once
    with pytest.raises(ValueError, match="high > low"):
        video.SignalStrip(["x"], 100, 40, ranges={"x": (1.0, 1.0)})


@pytest.fixture(scope="module")
def clip():
    from mjsocial import suite

    env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
    rng = np.random.default_rng(0)

    def policy(timestep):
        return int(rng.integers(1, 4)), {"risk": rng.uniform(0, 1, 2), "rho": 0.3}

    return video.record_episode(env, policy, width=160, height=120, max_steps=10)


def test_a_policy_s_late_or_odd_signals_do_not_stop_its_recording():
    """A signal that begins at step 3 (no strip: warned of, not drawn), then an infinite value: the episode
    records to the end, as it runs without a video."""
    from mjsocial import suite

    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    steps = []

    def policy(timestep):
        steps.append(timestep)
        return 1, ({"ttc": np.inf} if len(steps) > 3 else {})

    with pytest.warns(UserWarning, match=r"step 3: policy signals \['ttc'\] are not drawn"):
        recorded = video.record_episode(env, policy, width=64, height=48, max_steps=6)
    assert len(recorded.frames) == 7 == len(steps)


def test_recorded_episode_frames_have_one_layout(clip):
    assert len(clip.frames) == 11                              # reset + 10 steps
    shapes = {f.shape for f in clip.frames}
    assert shapes == {(120 + 40, 160 + 120 + 120, 3)}          # RGB | depth | map, signals strip below
    assert all(f.dtype == np.uint8 for f in clip.frames)
    assert not np.array_equal(clip.frames[0], clip.frames[-1])
    assert clip.metrics["episode_length"] == 10 and len(clip.rewards) == 10
    assert clip.episode_id.startswith("val-000-small")


@pytest.mark.parametrize("suffix", [".mp4", ".gif", ".webm"])
def test_write_video_is_readable(clip, tmp_path, suffix):
    path = video.write_video(clip.frames, tmp_path / f"ep{suffix}", fps=4)
    frames = video.read_video(path)
    assert frames.shape == (11,) + clip.frames[0].shape
    assert np.abs(frames.astype(int) - np.array(clip.frames, int)).mean() < 12  # lossy, but the same picture


def test_write_video_rejects_bad_frames(tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        video.write_video(np.zeros((2, 8, 8, 3), np.float32), tmp_path / "x.mp4", fps=4)
    # ffmpeg failed on 1e-9 fps (after the recording, in the CLI); a GIF at 300 fps came out at 100
    for name, fps in (("x.mp4", 0), ("x.mp4", float("inf")), ("x.mp4", True), ("x.mp4", 1e-9), ("x.mp4", 2000),
                      ("x.gif", 150)):
        with pytest.raises(ValueError, match=r"fps must be a number of frames per second in \[0.1, 1000\]"
                                             if name == "x.mp4" else r"in \[0.1, 100\] \(a GIF's frame delays"):
            video.write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / name, fps=fps)
    with pytest.raises(ValueError, match=r"x.png: unknown video suffix '.png'; use one of .mp4, "):
        video.write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "x.png", fps=4)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "dir.mp4").mkdir()
    with pytest.raises(ValueError, match=r"dir.mp4: exists and is not a file"):
        video.write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "dir.mp4", fps=4)
    assert [p.name for p in tmp_path.iterdir()] == ["dir.mp4"]


@pytest.mark.parametrize("suffix", [".webm", ".mkv", ".mp4", ".GIF", ".MP4"])
def test_the_same_frames_give_the_same_file_in_any_case_of_suffix(tmp_path, suffix):
    """Matroska and WebM files differed in 16 bytes of random ids; an upper-case .GIF failed in mediapy."""
    frames = np.zeros((3, 16, 16, 3), np.uint8)
    frames[:, 4:12, 4:12] = np.array([[[[200, 40, 40]]], [[[40, 200, 40]]], [[[40, 40, 200]]]], np.uint8)
    first = video.write_video(frames, tmp_path / f"a{suffix}", fps=8).read_bytes()
    assert video.write_video(frames, tmp_path / f"b{suffix}", fps=8).read_bytes() == first
    assert len(video.read_video(tmp_path / f"a{suffix}")) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"a{suffix}", f"b{suffix}"]


@pytest.mark.parametrize("frames", [1, 2, 5])
def test_short_videos_read_back_frame_for_frame(tmp_path, frames):
    """The zero- and one-step episodes (a STOP at once) give 1- and 2-frame files; a GIF of them used to
    read back as 13 and 26 frames."""
    clip = np.zeros((frames, 8, 8, 3), np.uint8)
    clip[..., 0] = (np.arange(frames) * 50)[:, None, None]
    for suffix in (".gif", ".mp4"):
        back = video.read_video(video.write_video(clip, tmp_path / f"c{suffix}", fps=8))
        assert len(back) == frames
        np.testing.assert_allclose(back[..., 0].mean(axis=(1, 2)), clip[..., 0].mean(axis=(1, 2)), atol=6)


def test_odd_frames_are_padded_to_yuv420p_sizes(tmp_path):
    """h264 in yuv420p needs even sizes; odd frames get a black column and row rather than a yuv444p file
    that browsers and QuickTime do not play."""
    frames = np.full((3, 9, 11, 3), 200, np.uint8)
    back = video.read_video(video.write_video(frames, tmp_path / "odd.mp4", fps=8))
    assert back.shape == (3, 10, 12, 3)
    assert back[:, :9, :11].mean() > 180 and back[:, 9:, :].max() < 40 and back[:, :, 11:].max() < 40
    import subprocess
    import imageio_ffmpeg
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(tmp_path / "odd.mp4")],
                           capture_output=True, text=True).stderr
    assert "yuv420p" in probe and "yuv444p" not in probe
    assert video.read_video(video.write_video(frames, tmp_path / "odd.gif", fps=8)).shape == (3, 9, 11, 3)


def test_a_video_written_through_a_symbolic_link_lands_at_its_target(tmp_path):
    target = tmp_path / "store" / "clip.mp4"
    target.parent.mkdir()
    target.write_bytes(b"old")
    (tmp_path / "link.mp4").symlink_to(target)
    video.write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "link.mp4", fps=4)
    assert (tmp_path / "link.mp4").is_symlink() and len(video.read_video(target)) == 2


def test_a_long_file_name_is_written(tmp_path):
    """The temporary file took the target's name and 26 characters more: a 244-character name failed."""
    path = tmp_path / ("v" * 240 + ".mp4")
    video.write_video(np.zeros((2, 8, 8, 3), np.uint8), path, fps=4)
    assert path.is_file() and [p.name for p in tmp_path.iterdir()] == [path.name]


def test_a_failed_encoding_leaves_no_file(tmp_path, monkeypatch):
    import mediapy

    def fail(self, image):
        raise RuntimeError("encoder died")

    monkeypatch.setattr(mediapy.VideoWriter, "add_image", fail)
    with pytest.raises(RuntimeError, match="encoder died"):
        video.write_video(np.zeros((2, 8, 8, 3), np.uint8), tmp_path / "x.mp4", fps=4)
    assert list(tmp_path.iterdir()) == []


def _frames(n, height=16, width=16):
    frames = np.zeros((n, height, width, 3), np.uint8)
    frames[:, 4:12, 4:12, 0] = (np.arange(n) * 40 + 20)[:, None, None]
    return frames


@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".gif"])
def test_a_video_writer_writes_the_file_write_video_writes(tmp_path, suffix):
    frames = _frames(4, 9, 11)   # odd sizes: padded as write_video pads them
    with video.VideoWriter(tmp_path / f"streamed{suffix}", fps=8) as writer:
        for frame in frames:
            writer.add(frame)
    assert writer.num_frames == 4
    whole = video.write_video(frames, tmp_path / f"whole{suffix}", fps=8)
    assert (tmp_path / f"streamed{suffix}").read_bytes() == whole.read_bytes()
    assert video.write_video(list(frames), tmp_path / f"list{suffix}", fps=8).read_bytes() == whole.read_bytes()


def test_a_video_writer_leaves_nothing_when_interrupted_and_keeps_what_was_there(tmp_path):
    path = tmp_path / "clip.mp4"
    path.write_bytes(b"an earlier video")
    with pytest.raises(KeyboardInterrupt):
        with video.VideoWriter(path, fps=8) as writer:
            writer.add(_frames(1)[0])
            raise KeyboardInterrupt
    assert path.read_bytes() == b"an earlier video" and [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


def test_a_video_writer_refuses_frames_unlike_the_first_by_name(tmp_path):
    writer = video.VideoWriter(tmp_path / "clip.mp4", fps=8)
    writer.add(_frames(1)[0])
    with pytest.raises(ValueError, match=r"clip.mp4: frame 1 is 16 x 18 px \(H x W\); the video's frames are 16 x 16"):
        writer.add(np.zeros((16, 18, 3), np.uint8))
    with pytest.raises(ValueError, match=r"clip.mp4: frame 1 must be a uint8 \(H, W, 3\) array, got float32"):
        writer.add(np.zeros((16, 16, 3), np.float32))
    writer.add(_frames(2)[1])
    writer.close()
    assert len(video.read_video(tmp_path / "clip.mp4")) == 2
    empty = video.VideoWriter(tmp_path / "empty.mp4", fps=8)
    with pytest.raises(ValueError, match="empty.mp4: no frames were added"):
        empty.close()
    assert not (tmp_path / "empty.mp4").exists()
    with pytest.raises(ValueError, match="unknown video suffix '.png'"):
        video.VideoWriter(tmp_path / "x.png")   # at once, not at the first frame


def test_a_recorded_episode_streams_to_its_file_and_keeps_no_frames(tmp_path):
    """500 frames of 320 x 240 took 983 MB as a list and its stacked copy; with a path, none are kept, and
    the file is the one the kept frames make."""
    from mjsocial import suite

    def run(**kwargs):
        env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
        rng = np.random.default_rng(0)
        return video.record_episode(env, lambda timestep: int(rng.integers(1, 4)), width=64, height=48,
                                    max_steps=5, **kwargs)

    streamed = run(path=tmp_path / "streamed.mp4", fps=4)
    kept = run()
    assert streamed.frames == [] and streamed.num_frames == 6 == len(kept.frames)
    assert streamed.metrics == kept.metrics
    assert (tmp_path / "streamed.mp4").read_bytes() == video.write_video(kept.frames, tmp_path / "kept.mp4",
                                                                         fps=4).read_bytes()


def test_a_recording_that_fails_leaves_no_file(tmp_path):
    from mjsocial import suite

    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    steps = []

    def policy(timestep):
        steps.append(timestep)
        if len(steps) == 3:
            raise RuntimeError("policy failed")
        return 1

    with pytest.raises(RuntimeError, match="policy failed"):
        video.record_episode(env, policy, width=64, height=48, path=tmp_path / "clip.mp4")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="fps must be a number"):   # before the episode starts
        video.record_episode(env, policy, path=tmp_path / "clip.mp4", fps=0)
    assert len(steps) == 3


def _timestep(rho, phi):
    return types.SimpleNamespace(observation={"pointgoal_with_gps_compass": np.array([rho, phi], np.float32)})


def test_scripted_policy_turns_toward_the_goal_then_drives():
    policy = video_cli.ScriptedPolicy(specs.DiscreteArray(4))
    assert policy(_timestep(3.0, 0.5))[0] == DiscreteAction.TURN_LEFT
    assert policy(_timestep(3.0, -0.5))[0] == DiscreteAction.TURN_RIGHT
    assert policy(_timestep(3.0, math.radians(10)))[0] == DiscreteAction.MOVE_FORWARD
    action, signals = policy(_timestep(0.1, 0.0))
    assert action == DiscreteAction.STOP and signals["goal_m"] == pytest.approx(0.1)
    twist_spec = specs.BoundedArray((2,), float, [-1.0, -1.5], [1.0, 1.5])
    v, omega = video_cli.ScriptedPolicy(twist_spec)(_timestep(3.0, 1.2))[0]
    assert v == 0.0 and omega == 1.5


def test_random_policy_is_seeded():
    a = video_cli.RandomPolicy(specs.DiscreteArray(4), seed=3)
    b = video_cli.RandomPolicy(specs.DiscreteArray(4), seed=3)
    actions = [a(None) for _ in range(50)]
    assert actions == [b(None) for _ in range(50)] and set(actions) <= {0, 1, 2, 3}
    twist = video_cli.RandomPolicy(specs.BoundedArray((2,), float, [-1.0, -1.5], [1.0, 1.5]))(None)
    assert twist.shape == (2,) and abs(twist[0]) <= 1.0 and abs(twist[1]) <= 1.5


def test_cli_writes_one_video_per_episode(tmp_path, capsys):
    code = mjsocial_cli.main(["video", "--task", "small", "--episodes", "1", "--max-steps", "5", "--policy",
                           "scripted", "--width", "96", "--height", "64", "--out", str(tmp_path)])
    assert code == 0
    path, metrics = capsys.readouterr().out.strip().split(" ", 1)
    assert path == str(tmp_path / "small_val-000-small_0000.mp4")
    assert json.loads(metrics)["episode_length"] <= 5
    frames = video.read_video(path)
    assert frames.shape[1:] == (64 + 40, 96 + 64 + 64, 3) and 2 <= len(frames) <= 6


def test_cli_refuses_videos_already_there_unless_told_to_overwrite(tmp_path, capsys):
    """A second run into the same --out replaced the first run's videos without a word."""
    args = ["video", "--task", "small", "--episodes", "2", "--max-steps", "1", "--width", "32", "--height", "24",
            "--out", str(tmp_path)]
    mine = tmp_path / "small_val-000-small_0001.mp4"
    mine.write_bytes(b"someone's video")
    assert mjsocial_cli.main(args) == 2
    err = capsys.readouterr().err
    assert f"--out {tmp_path}: 1 of the videos to write are there already ({mine}); pass --overwrite" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [mine.name]   # nothing recorded, nothing touched
    assert mine.read_bytes() == b"someone's video"
    assert mjsocial_cli.main(args + ["--overwrite"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small_val-000-small_0000.mp4", mine.name]
    assert len(video.read_video(mine)) == 2


def test_cli_refuses_what_is_in_the_way_before_recording(tmp_path, capsys):
    """A directory where the second video goes, or a --out that is a dangling link, failed only after every
    episode was recorded, naming a hidden temporary file; a width past the GL backend's limit ended in
    MuJoCo's FatalError."""
    (tmp_path / "small_val-000-small_0001.gif").mkdir()
    base = ["video", "--task", "small", "--max-steps", "1", "--width", "32", "--height", "24"]
    assert mjsocial_cli.main(base + ["--episodes", "2", "--format", "gif", "--out", str(tmp_path)]) == 2
    assert "small_val-000-small_0001.gif: exists and is not a file" in capsys.readouterr().err
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    assert mjsocial_cli.main(base + ["--out", str(tmp_path / "link")]) == 2
    assert f"--out {tmp_path / 'link'}: is a symbolic link to {tmp_path / 'nowhere'}, which does not exist" \
        in capsys.readouterr().err
    assert mjsocial_cli.main(base + ["--out", str(tmp_path / "link" / "sub")]) == 2
    assert f"{tmp_path / 'link'} is a symbolic link to" in capsys.readouterr().err
    assert mjsocial_cli.main(base + ["--fps", "300", "--format", "gif", "--out", str(tmp_path / "v")]) == 2
    assert "fps must be a number of frames per second in [0.1, 100]" in capsys.readouterr().err
    from mjsocial.sensors import gl

    context = gl.create_context(1, 1)
    too_wide = gl.max_image_size() + 1   # 16385 on llvmpipe
    context.free()
    wide = base[:-4] + ["--width", str(too_wide), "--height", "24", "--format", "webm", "--out", str(tmp_path / "v")]
    assert mjsocial_cli.main(wide) == 2
    assert f"cannot render {too_wide}×24 pixels: MuJoCo could not make an offscreen buffer" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "small_val-000-small_0001.gif"]
    # An RGB panel GL renders, whose frame (with the depth and map panels) is too wide for h264: refused
    # before recording (libx264 failed after it, with a traceback); and a video's name a dangling link
    # into a missing folder takes (ffmpeg failed after the recording)
    wide = base[:-4] + ["--width", "16300", "--height", "64", "--out", str(tmp_path / "w")]
    assert mjsocial_cli.main(wide) == 2
    assert "h264 takes at most 16384 px a side" in capsys.readouterr().err
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "small_val-000-small_0001.mp4").symlink_to(tmp_path / "gone" / "v.mp4")
    assert mjsocial_cli.main(base + ["--out", str(tmp_path / "d"), "--overwrite"]) == 2
    assert f"a symbolic link to {tmp_path / 'gone' / 'v.mp4'}, whose folder does not exist" in capsys.readouterr().err


def test_a_clip_keeps_its_own_metrics_when_the_env_goes_on():
    """A clip's metrics read whatever episode the env was on: after a second recording, the second's."""
    from mjsocial import suite

    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "humans": False})
    first = video.record_episode(env, lambda timestep: 2, width=32, height=24, max_steps=3)
    second = video.record_episode(env, lambda timestep: 2, width=32, height=24, max_steps=7)
    assert (first.metrics["episode_length"], second.metrics["episode_length"]) == (3, 7)
    assert first.episode_id != second.episode_id
    env.reset()
    open_clip = video.EpisodeVideo(env, 32, 24)
    env.step(2)
    assert open_clip.metrics["episode_length"] == 1
    env.reset()
    with pytest.raises(ValueError, match=f"episode {open_clip.episode_id}: the env has gone on to another episode"):
        open_clip.metrics
    open_clip.close()
    env.close()


def test_cli_names_apart_the_videos_of_an_episode_id_two_scenes_use(split_with_a_shared_episode_id, tmp_path,
                                                                     capsys):
    """Named {task}_{episode_id}, the second replaced the first within one run (11 episodes, 10 files)."""
    out = tmp_path / "v"
    data = split_with_a_shared_episode_id
    assert mjsocial_cli.main(["video", "--task", "all", "--data-dir", str(data), "--episodes", "11", "--max-steps", "1",
                              "--width", "32", "--height", "24", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert len(names) == 11 and {"all_val-000-small_0.mp4", "all_val-001-medium_0.mp4"} <= set(names)
    assert "all_val-000-small_0001.mp4" in names   # ids no other scene uses keep their short names
    assert len(capsys.readouterr().out.strip().splitlines()) == 11


def test_cli_takes_a_split_directory_as_eval_does(split_with_a_shared_episode_id, tmp_path, capsys):
    out = tmp_path / "v"
    data = split_with_a_shared_episode_id
    assert mjsocial_cli.main(["video", "--task", "small", "--split", str(data), "--split-name", "val", "--episodes",
                              "1", "--max-steps", "1", "--width", "32", "--height", "24", "--out", str(out)]) == 0
    assert [p.name for p in out.iterdir()] == ["small_0.mp4"]   # the copy's episode id, not the shipped one
    code = mjsocial_cli.main(["video", "--split", str(data), "--out", str(tmp_path / "w")])
    assert code == 2 and "several splits with episodes (test, train, val)" in capsys.readouterr().err


def test_cli_refuses_more_episodes_than_the_split_has(tmp_path, capsys):
    code = mjsocial_cli.main(["video", "--task", "small", "--episodes", "1000", "--out", str(tmp_path)])
    assert code == 2 and "1000" in capsys.readouterr().err


@pytest.mark.parametrize("floor_height", [0.0, -1.5, 3.0])
def test_follow_camera_aims_above_the_robots_floor(floor_height):
    """The look-at point is ``lookat_height`` above the floor the robot stands on, not above z = 0 (scenes
    built from mesh files keep the mesh's floor height): the robot stays on the optical axis."""
    import mujoco

    camera = mujoco.MjvCamera()
    follow = video.FollowCamera()
    follow.place(camera, (1.0, -2.0, 0.3), floor_height)
    assert camera.lookat.tolist() == pytest.approx([1.0, -2.0, floor_height + follow.lookat_height])
    assert camera.azimuth == pytest.approx(math.degrees(0.3))


def test_follow_camera_sees_the_robot_at_the_start_of_each_episode():
    """At 5 m and -65° a wall behind a robot starting near it hid the robot in 3 of these 10 episodes."""
    import mujoco

    from mjsocial import suite
    from mjsocial.sensors import RgbCamera, free_camera

    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0})
    env.reset()
    model = env.physics.model.ptr
    without_robot = mujoco.MjvOption()
    without_robot.geomgroup[constants.GROUP_ROBOT] = 0
    seen = RgbCamera(model, free_camera(model), 160, 120)
    hidden = RgbCamera(model, seen.camera, 160, 120, scene_option=without_robot)
    try:
        for episode in range(10):
            if episode:
                env.reset()
            video.FollowCamera().place(seen.camera, env.physics.robot_pose(), env.physics.scene.asset.floor_height)
            data = env.physics.data.ptr
            robot_pixels = np.any(seen.render(data) != hidden.render(data), axis=-1).sum()
            assert robot_pixels > 100, (env.task.episode.episode_id, robot_pixels)
    finally:
        seen.close()
        hidden.close()


def test_metrics_before_the_first_step_are_refused_by_name():
    from mjsocial import suite

    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "humans": False})
    clip = video.record_episode(env, lambda timestep: 1, width=32, height=24, max_steps=0)
    assert len(clip.frames) == 1
    with pytest.raises(ValueError, match="episode metrics need at least one step; none has been taken"):
        clip.metrics


def test_topdown_map_of_a_map_away_from_the_origin_with_the_robot_facing_north():
    """A 3 x 2 m map whose corner is at (-1, 2): world (0, 3.5) is 1 m right and 0.5 m below the top edge
    (40 px per metre here); a robot at yaw 90 deg draws its heading tick straight up."""
    nm = NavMap(free=np.ones((40, 60), bool), origin=(-1.0, 2.0), resolution=0.05, robot_radius=0.25)
    view = video.MapView(nm, (120, 80))
    np.testing.assert_allclose(view.world_to_pixel([0.0, 3.5]), [40.0, 20.0])
    image = video.topdown_map(nm, np.array([[0.5, 3.0, math.pi / 2]]), size=(120, 80))
    x, y = (int(v) for v in view.world_to_pixel([0.5, 3.0]) + (0, -7))
    assert tuple(int(c) for c in image[y, x]) == video.HEADING


def test_a_state_task_video_draws_the_hulls_it_collides_with():
    """A state-mode model has no visual mesh: the RGB panel shows its collision hulls (geom group 3)."""
    from mjsocial import suite

    for task, shown in (("medium_state", 1), ("small", 0)):
        env = suite.load("socialnav", task, task_kwargs={"seed": 0})
        env.reset()
        clip = video.EpisodeVideo(env, width=64, height=48)
        try:
            assert clip._rgb.option.geomgroup[constants.GROUP_COLLISION] == shown, task
        finally:
            clip.close()
            env.close()


def test_the_follow_camera_sees_the_robot_under_a_ceiling():
    """Every scan has a ceiling, and the follow camera (4 m up) looked at its top: 97 % of an RGB panel was
    the roof. Its near plane now cuts the view 2 m above the floor."""
    import mujoco

    from mjsocial.sensors.rgb import RgbCamera, free_camera

    xml = """<mujoco><worldbody>
      <geom type="plane" size="5 5 0.1" rgba="0.5 0.5 0.5 1"/>
      <geom name="robot" type="cylinder" size="0.25 0.6" pos="0 0 0.6" rgba="1 0 0 1"/>
      <geom name="ceiling" type="box" size="5 5 0.05" pos="0 0 2.6" rgba="1 1 1 1"/></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    follow = video.FollowCamera()
    red = {}
    for near in (None, follow.near_plane()):
        with RgbCamera(model, free_camera(model), 64, 48, near=near) as cam:
            follow.place(cam.camera, (0.0, 0.0, 0.3))
            image = cam.render(data).astype(int)
        red[near is None] = ((image[..., 0] > 100) & (image[..., 0] > 3 * image[..., 1])).mean()
    assert red[True] == 0.0 and red[False] > 0.01, red   # the ceiling hid the robot; cut away, it shows
    assert 2.0 < follow.near_plane() < 4.0   # above the robot (at the look-at point, 4 m away)
    assert video.FollowCamera(cut_height=None).near_plane() is None
    assert video.FollowCamera(elevation=-20.0).near_plane() is None
    with pytest.raises(ValueError, match="near must be a clipping distance > 0 m or None, got -1"):
        RgbCamera(model, free_camera(model), 8, 8, near=-1)


def test_the_gymnasium_render_is_the_video_s_rgb_panel():
    """Both follow the robot with the same camera; the Gymnasium render lacked the near plane that cuts
    the view above the robot (28 % of the pixels differed)."""
    from mjsocial.suite.gym import SocialNavEnv

    env = SocialNavEnv("medium_state", task_kwargs={"seed": 0}, render_mode="rgb_array", render_size=(160, 120))
    timestep = env.dm_env.reset()
    clip = video.EpisodeVideo(env.dm_env, 160, 120)
    frame = clip.add(timestep)
    np.testing.assert_array_equal(env.render()[16:], frame[16:120, :160])   # below the panel's label
    clip.close()
    env.close()


def test_the_follow_camera_shows_the_robot_orange_not_washed_out():
    """The headlight, the sun and MuJoCo's default specular lit the robot's top to yellow-white: 89 % of its
    pixels had a saturated channel, mean RGB (246, 217, 92) for its (217, 115, 26)."""
    import mujoco

    from mjsocial import suite

    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0})
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    camera = mujoco.MjvCamera()
    video.FollowCamera().place(camera, env.physics.robot_pose(), env.physics.scene.asset.floor_height)
    option = env.physics.scene.view_option()
    with mujoco.Renderer(model, 240, 320) as renderer:
        renderer.update_scene(data, camera=camera, scene_option=option)
        rgb = renderer.render().astype(float)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=camera, scene_option=option)
        chassis = renderer.render()[..., 0] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "robot/chassis")
    pixels = rgb[chassis]
    assert len(pixels) > 500
    assert (pixels >= 254).any(axis=1).mean() < 0.05
    red, green, blue = pixels.mean(axis=0)
    assert 0.45 < green / red < 0.7 and blue / red < 0.35   # the material's 0.53 and 0.12
