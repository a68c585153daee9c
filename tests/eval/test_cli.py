"""``mjsocial eval`` and ``mjsocial eval compare`` through the command line (`mjsocial.cli.main`)."""

import contextlib
import io
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path
import time

import pytest

from eval import leaderboard, results, runner
from mjsocial import cli
from mjsocial.suite.scenes import DEFAULT_DATA_DIR

BASE = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "2", "--max-steps", "10"]


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """An evaluation directory written by the CLI with two workers, and what it printed."""
    out = tmp_path_factory.mktemp("cli") / "run"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(BASE + ["--workers", "2", "--out", str(out)]) == 0
    return out, printed.getvalue()


def test_eval_prints_the_table_and_writes_the_results(evaluated):
    out, printed = evaluated
    for name in (results.RESULTS_FILE, results.EPISODES_JSON, results.EPISODES_CSV, results.TABLE_FILE):
        assert (out / name).is_file()
    assert "SR" in printed and "Total" in printed and "2 episodes" in printed
    saved = json.loads((out / results.RESULTS_FILE).read_text())
    assert saved["run"]["workers"] == 2
    assert saved["command"].startswith("mjsocial eval --policy eval_policies:GoalSeeker --split val")


def test_the_recorded_command_reproduces_the_episodes_bit_for_bit_with_one_worker(evaluated, tmp_path):
    out, _ = evaluated
    words = shlex.split(json.loads((out / results.RESULTS_FILE).read_text())["command"])[1:]
    words[words.index("--workers") + 1] = "1"
    words[words.index("--out") + 1] = str(tmp_path)
    assert cli.main(words) == 0
    assert (tmp_path / results.EPISODES_JSON).read_bytes() == (out / results.EPISODES_JSON).read_bytes()
    first, again = (json.loads((d / results.RESULTS_FILE).read_text()) for d in (out, tmp_path))
    assert first["summary"] == again["summary"]



@pytest.mark.parametrize("task, given, expected", [("falcon", None, "falcon"), ("all", None, "robosense"),
                                                    ("falcon", "robosense", "robosense")])
def test_the_protocol_defaults_to_the_tasks(tmp_path, task, given, expected):
    """``--task falcon`` evaluates under Falcon's protocol unless ``--protocol`` says otherwise, and
    results.json and the recorded command say which."""
    words = ["eval", "--policy", "eval_policies:GoalSeeker", "--task", task, "--episodes", "1", "--max-steps", "3",
             "--out", str(tmp_path)] + ([] if given is None else ["--protocol", given])
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(words) == 0
    saved = json.loads((tmp_path / results.RESULTS_FILE).read_text())
    assert saved["protocol"]["name"] == saved["task"]["config"]["protocol"] == expected
    assert f"--protocol {expected} --task {task}" in saved["command"]

def test_compare_writes_the_leaderboard(evaluated, tmp_path, capsys):
    out, _ = evaluated
    assert cli.main(["eval", "compare", str(out), "--reference", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "| 1 | goal_seeker |" in printed and "Falcon (baseline) †" in printed
    assert (tmp_path / leaderboard.MARKDOWN_FILE).is_file() and (tmp_path / leaderboard.PNG_FILE).is_file()


def test_missing_video_module_is_skipped_with_a_message(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(runner, "video_module_missing", lambda: "the video module mjsocial.video is missing")
    args = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "1", "--max-steps", "2"]
    assert cli.main(args + ["--video", "1", "--out", str(tmp_path)]) == 0
    assert "skipping --video 1: the video module mjsocial.video is missing" in capsys.readouterr().err
    assert not (tmp_path / "videos").exists()


def _split_without_episodes(tmp_path):
    root = tmp_path / "built"
    (root / "val").mkdir(parents=True)
    return str(root)


def _split_with_empty_episode_file(tmp_path):
    root = tmp_path / "empty_file"
    root.mkdir()
    (root / "scenes").symlink_to(DEFAULT_DATA_DIR / "scenes")
    shutil.copytree(DEFAULT_DATA_DIR / "val", root / "val", ignore=shutil.ignore_patterns("content"))
    return str(root)


def _a_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("not a directory")
    return str(path)


@pytest.mark.parametrize("change, message", [
    ({"--split": _split_without_episodes}, "built: no split folder with episodes"),
    ({"--split": _split_with_empty_episode_file}, "no episodes"),
    ({"--split": lambda t: str(t / "absent")}, "absent': neither one of train, val, test nor a directory"),
    ({"--split": ""}, "--split '': neither one of train, val, test nor a directory"),
    ({"--policy": "nope"}, "unknown policy 'nope'"),
    ({"--policy": lambda t: str(t)}, "a directory, not a checkpoint file"),
    ({"--policy": lambda t: str(t / "missing.pt")}, "missing.pt: no such checkpoint file"),   # said: unknown policy
    ({"--policy": "missing.pt"}, "no such checkpoint file .*missing.pt.*nor a baseline \\(random"),
    ({"--policy": "my_policies"}, "unknown policy 'my_policies'"),
    ({"--policy": "mypkg.policies"}, "a policy in a module is named module:callable"),
    ({"--protocol": "habitat"}, r"unknown protocol 'habitat'; valid protocols: \['falcon', 'robosense'\]"),
    ({"--episodes": "999"}, "--episodes 999: split 'val' of .* has only 30 episodes"),
    ({"--task": "tiny"}, "unknown task 'tiny'"),
    ({"--policy": None}, "--policy is required"),
    ({"--policy": "eval.baselines.oracle:OraclePolicy"}, r"OraclePolicy must take a seed= keyword argument"),
    ({"--out": lambda t: _a_file(t)}, r"--out .*a_file: exists and is not a directory"),
    ({"--policy": "os:path"}, r"--policy os:path: path is a module, not a callable that makes a Policy"),
])
def test_bad_input_is_a_one_line_error_with_exit_code_2(change, message, tmp_path, capsys):
    options = {"--policy": "eval_policies:GoalSeeker", "--episodes": "1", "--max-steps": "2",
               "--out": str(tmp_path / "out")}
    for option, value in change.items():
        options[option] = value(tmp_path) if callable(value) else value
    argv = ["eval"] + [word for option, value in options.items() if value is not None for word in (option, value)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mjsocial: error: ")
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv", [["eval", "--policy", "random", "--episodes", "1", "--max-steps", "2"],
                                  ["video", "--task", "small", "--episodes", "1", "--max-steps", "1"],
                                  ["scenes", "build", "--split", "val", "--num-scenes", "1"],
                                  ["bench", "--steps", "10", "--blocks", "1"],
                                  ["eval", "compare", "no_such_evaluation"]])
def test_an_empty_out_is_refused_not_read_as_the_current_directory(argv, tmp_path, monkeypatch, capsys):
    """pathlib reads "" as ".": `eval --out ""` ran the split and wrote its results where it was started."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv + ["--out", ""]) == 2
    assert "--out '': an empty path (it would write into the current directory)" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_directory_named_by_spaces_is_an_output_directory(tmp_path, monkeypatch):
    from mjsocial.cli import check_output_dir

    monkeypatch.chdir(tmp_path)
    (tmp_path / " ").mkdir()
    check_output_dir(" ")
    check_output_dir(" /sub")


@pytest.mark.parametrize("value", ["0", "-8", "inf", "nan", "fast"])
def test_a_frame_rate_that_is_not_positive_is_refused_as_the_command_line_is_parsed(value, tmp_path, monkeypatch,
                                                                                     capsys):
    _refuse_work(monkeypatch)   # it was refused only after the first episode was recorded
    with pytest.raises(SystemExit):
        cli.main(["video", "--fps", value, "--out", str(tmp_path / "out")])
    assert "argument --fps: must be a " in capsys.readouterr().err


def test_compare_of_a_directory_without_results_is_an_error(tmp_path, capsys):
    assert cli.main(["eval", "compare", str(tmp_path)]) == 2
    assert "no results.json" in capsys.readouterr().err
    assert cli.main(["eval", "compare", str(tmp_path / "typo")]) == 2
    assert "typo: no such file or directory" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["glfw", "bogus"])
def test_a_bad_gl_backend_is_a_one_line_error(tmp_path, value):
    """MUJOCO_GL is read when mujoco is first imported, so this needs a fresh process."""
    import os
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "mjsocial.cli", "eval", "--policy", "random", "--episodes", "1",
                           "--out", str(tmp_path)], env=dict(os.environ, MUJOCO_GL=value),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"mjsocial: error: environment variable MUJOCO_GL={value!r} is not a valid offscreen backend for "
        "mjsocial; valid values: egl, osmesa (or leave it unset to try egl then osmesa)"]


def test_bad_input_found_in_a_worker_is_the_same_one_line_error(tmp_path, capsys):
    """The forward baseline refuses a task without an obstacle sensor when its episode starts: with two
    workers that happens in a worker, and the error reads as it does with one."""
    errors = []
    for workers in ("1", "2"):
        words = ["eval", "--policy", "forward", "--task", "all_state", "--episodes", "2", "--max-steps", "3",
                 "--workers", workers, "--out", str(tmp_path / workers)]
        assert cli.main(words) == 2
        errors.append(capsys.readouterr().err.strip().splitlines()[-1])
    assert errors[0] == errors[1]
    assert errors[0].startswith("mjsocial: error: the forward baseline needs an obstacle sensor")


def test_a_second_evaluation_into_the_same_directory_replaces_the_first(tmp_path):
    """Its files, and the first run's videos, which would otherwise pass for the second's."""
    out = tmp_path / "run"
    base = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "1", "--max-steps", "2", "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base + ["--seed", "1", "--video", "1"]) == 0
        assert len(list((out / "videos").glob("*.mp4"))) == 1
        (out / "videos" / "notes.txt").write_text("mine")
        assert cli.main(base + ["--seed", "2"]) == 0
    assert json.loads((out / results.RESULTS_FILE).read_text())["seed"] == 2
    assert sorted(p.name for p in (out / "videos").iterdir()) == ["notes.txt"]   # only the videos went
    assert not list(out.glob(".*.tmp"))


def test_a_directory_that_holds_no_evaluation_keeps_its_files(tmp_path, capsys):
    """--out used to delete every videos/*.mp4 and overwrite a table.txt there, evaluation or not."""
    out = tmp_path / "project"
    (out / "videos").mkdir(parents=True)
    (out / "videos" / "lecture.mp4").write_bytes(b"mine")
    base = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "1", "--max-steps", "2", "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base + ["--video", "1"]) == 0
    assert (out / "videos" / "lecture.mp4").read_bytes() == b"mine"   # not this command's video
    assert len(list((out / "videos").glob("*.mp4"))) == 2
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base) == 0                                    # a rerun removes its own video only
    assert [p.name for p in (out / "videos").iterdir()] == ["lecture.mp4"]
    (out / results.RESULTS_FILE).unlink()                             # now the table is nobody's
    table = (out / results.TABLE_FILE).read_bytes()
    assert cli.main(base) == 2
    assert f"--out {out}: holds table.txt, episodes.json, episodes.csv but no results.json" in capsys.readouterr().err
    assert (out / results.TABLE_FILE).read_bytes() == table


def test_someone_elses_file_where_a_video_goes_is_refused_before_the_episodes_run(tmp_path, capsys):
    """A file named as one of this run's videos, and not a previous evaluation's, was replaced unseen."""
    out = tmp_path / "project"
    base = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "1", "--max-steps", "2", "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base + ["--video", "1"]) == 0
    [video] = (out / "videos").glob("*.mp4")
    (out / results.RESULTS_FILE).unlink()
    (out / results.TABLE_FILE).unlink()
    (out / results.EPISODES_JSON).unlink()
    (out / results.EPISODES_CSV).unlink()
    video.write_bytes(b"mine")                     # now nobody's evaluation lists it
    assert cli.main(base + ["--video", "1"]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: 1 of the videos to write are there already and are not a previous evaluation's " \
           f"({video}: someone else's, or those of a run cut short); pass --overwrite" in err
    assert video.read_bytes() == b"mine" and sorted(p.name for p in out.iterdir()) == ["videos"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base) == 0                 # no video to write: nothing in the way
    assert video.read_bytes() == b"mine"
    for name in (results.RESULTS_FILE, results.TABLE_FILE, results.EPISODES_JSON, results.EPISODES_CSV):
        (out / name).unlink()                      # as a run cut short before its results leaves it
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base + ["--video", "1", "--overwrite"]) == 0
    assert video.read_bytes() != b"mine" and (out / results.RESULTS_FILE).is_file()


def _in_the_way(tmp_path):
    """A file F, where the commands below are told to write their output (F or F/sub)."""
    path = tmp_path / "F"
    path.write_text("x\n")
    return path


def _refuse_work(monkeypatch):
    """Make the expensive part of each command fail the test if it starts."""
    from mjsocial import video

    def work(*args, **kwargs):
        raise AssertionError("the work ran before the output directory was checked")

    monkeypatch.setattr(runner, "evaluate", work)
    monkeypatch.setattr(video, "record_episode", work)


@pytest.mark.parametrize("argv, message", [
    (BASE + ["--out", "{F}/sub"], "--out {F}/sub: {F} exists and is not a directory"),
    (["video", "--episodes", "1", "--max-steps", "2", "--out", "{F}"], "--out {F}: exists and is not a directory"),
    (["eval", "compare", "{run}", "--out", "{F}"], "--out {F}: exists and is not a directory"),
    (["eval", "compare", "{run}", "--out", "{F}/board"], "--out {F}/board: {F} exists and is not a directory"),
])
def test_an_output_path_in_the_way_is_refused_before_the_work(argv, message, evaluated, tmp_path, monkeypatch,
                                                              capsys):
    """Not after every episode ran (or every video was recorded), as a NotADirectoryError/FileExistsError."""
    names = {"F": _in_the_way(tmp_path), "run": evaluated[0]}
    _refuse_work(monkeypatch)
    assert cli.main([word.format(**names) for word in argv]) == 2
    assert capsys.readouterr().err == f"mjsocial: error: {message.format(**names)}\n"


@pytest.mark.parametrize("inside, message", [
    ("videos", "--out {out}/videos: exists and is not a directory"),
    (results.RESULTS_FILE, "--out {out}: {out}/results.json is a directory, where the evaluation writes a file"),
])
def test_an_output_file_in_the_way_is_refused_before_the_episodes(inside, message, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    out.mkdir()
    if inside == results.RESULTS_FILE:
        (out / inside).mkdir()
    else:
        (out / inside).write_text("x")
    _refuse_work(monkeypatch)
    assert cli.main(BASE + ["--video", "1", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"mjsocial: error: {message.format(out=out)}\n"


def test_an_os_error_is_a_one_line_error_with_exit_code_2(evaluated, tmp_path, capsys):
    """Here leaderboard.md is a directory: the write fails with IsADirectoryError, which reads as an error
    (exit code 2), not a traceback."""
    (tmp_path / leaderboard.MARKDOWN_FILE).mkdir()
    assert cli.main(["eval", "compare", str(evaluated[0]), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mjsocial: error: [Errno 21] Is a directory: ") and err.count("\n") == 1
    assert leaderboard.MARKDOWN_FILE in err


SEEDS = "in [0, 4294967295]"  # numpy's seeds


@pytest.mark.parametrize("argv, flag, bound, value", [
    (BASE, "--episodes", ">= 1", "0"),
    (BASE, "--episodes", ">= 1", "two"),
    (BASE, "--workers", ">= 1", "0"),
    (BASE, "--video", ">= 0", "-1"),
    (BASE, "--seed", SEEDS, "-1"),
    (BASE, "--seed", SEEDS, str(2**32)),
    (BASE, "--max-steps", "in [1, 500]", "0"),
    (["video"], "--episodes", ">= 1", "0"),
    (["video"], "--width", ">= 1", "0"),
    (["video"], "--height", ">= 1", "-5"),
    (["video"], "--seed", SEEDS, "-1"),
    (["video"], "--max-steps", ">= 1", "0"),
    (BASE, "--max-steps", "in [1, 500]", "501"),   # was accepted: a 100000-step episode ran
])
def test_a_count_out_of_range_is_refused_as_the_command_line_is_parsed(argv, flag, bound, value, tmp_path,
                                                                       monkeypatch, capsys):
    _refuse_work(monkeypatch)
    with pytest.raises(SystemExit) as exit:
        cli.main(argv + [flag, value, "--out", str(tmp_path / "out")])
    assert exit.value.code == 2
    got = value if value.lstrip("-").isdigit() else repr(value)
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        f": error: argument {flag}: must be an integer {bound}, got {got}")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers", ["1", "2"])
@pytest.mark.parametrize("policy, step, error", [
    ("FailsAtStep3", 3, "ValueError: operands could not be broadcast together"),
    ("InvalidAction", 0, "ValueError: unknown discrete action 7")])
def test_a_failing_policy_is_reported_with_its_episode_and_traceback(tmp_path, capsys, workers, policy, step,
                                                                     error):
    """A policy's own ValueError (or its invalid action) used to be printed as one line of bad input: no
    episode, no step, no traceback to find the failing line."""
    out = tmp_path / "run"
    argv = ["eval", "--policy", f"eval_policies:{policy}", "--episodes", "2", "--max-steps", "10",
            "--workers", workers, "--out", str(out)]
    with pytest.raises(RuntimeError) as raised:
        cli.main(argv)
    message = str(raised.value)
    where = rf"episode 'val-000-small_\d+' of scene 'val-000-small' failed at step {step}: {error}"
    assert re.search(("EpisodeError: " if workers == "2" else "^") + where, message), message
    if workers == "2":   # the worker's traceback, down to the policy's line
        assert "Traceback" in message and ("eval_policies.py" in message or policy == "InvalidAction")
    else:
        assert isinstance(raised.value, runner.EpisodeError) and isinstance(raised.value.__cause__, ValueError)
    assert not (out / results.RESULTS_FILE).exists()


def _files(directory: Path) -> dict:
    return {str(path.relative_to(directory)): path.read_bytes() for path in sorted(directory.rglob("*"))
            if path.is_file()}


def test_a_run_without_people_or_with_short_episodes_says_so_in_its_header(tmp_path):
    """Its PSC 1.0 and H-Coll 0 were printed under the same header as a standard run's."""
    out = tmp_path / "run"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "1", "--max-steps", "3",
                         "--no-humans", "--out", str(out)]) == 0
    header = printed.getvalue().splitlines()[0]
    assert " | 1 episodes | no humans | episodes cut at 3 steps (not 500) | mjsocial " in header
    assert (out / results.TABLE_FILE).read_text().splitlines()[0] == header
    board = leaderboard.compare([out])   # alone, no difference between rows to note: its task cell says so
    assert "| robosense | all, no humans, episodes cut at 3 steps (not 500) | val |" in board


@pytest.mark.parametrize("content, message", [
    (b"", r"the \.pkl checkpoint loader could not read it \(EOFError: Ran out of input\)"),
    (b"garbage", r"the \.pkl checkpoint loader could not read it \(UnpicklingError: "),
    (None, r"the \.pkl checkpoint loader returned dict, not a Policy"),
])
def test_a_checkpoint_its_loader_cannot_read_is_a_one_line_error_naming_it(content, message, tmp_path, monkeypatch,
                                                                            capsys):
    """A corrupt file gave an uncaught UnpicklingError or EOFError, and a loader returning something else an
    AttributeError, neither naming the file."""
    import pickle

    path = tmp_path / "policy.pkl"
    path.write_bytes(pickle.dumps({"weights": [1.0]}) if content is None else content)
    monkeypatch.setitem(runner.CHECKPOINT_LOADERS, ".pkl", lambda file, seed: pickle.loads(file.read_bytes()))
    assert cli.main(["eval", "--policy", str(path), "--episodes", "1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(f"^mjsocial: error: --policy {re.escape(str(path))}: {message}", err)


@pytest.mark.parametrize("before", [["--out", "{board}"], ["--policy", "random", "--episodes", "3"]])
def test_evaluation_options_before_compare_are_refused_not_dropped(before, evaluated, tmp_path, capsys):
    """`eval --out DIR compare RUN` exited 0 and wrote no leaderboard: compare's own --out default replaced it."""
    argv = ["eval"] + [word.format(board=tmp_path / "board") for word in before] + ["compare", str(evaluated[0])]
    assert cli.main(argv) == 2
    flags = ", ".join(word for word in before if word.startswith("--"))
    assert capsys.readouterr().err.startswith(f"mjsocial: error: {flags}: option")
    assert not (tmp_path / "board").exists()


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_an_output_directory_that_cannot_be_made_is_refused_before_the_work_even_as_root(tmp_path, capsys,
                                                                                           monkeypatch):
    """`--out /proc/x` ran every episode, then failed to write: for root, os.access says yes to any directory."""
    _refuse_work(monkeypatch)
    assert cli.main(BASE + ["--out", "/proc/mjsocial-out"]) == 2
    assert capsys.readouterr().err.startswith("mjsocial: error: --out /proc/mjsocial-out: directory /proc is not "
                                              "writable")


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_failed_rerun_leaves_the_evaluation_before_it_whole(tmp_path, workers):
    """The rerun cleared the earlier evaluation (results, episodes, table, videos) before its own episodes
    ran: a policy failing at its third episode, or Ctrl-C, lost a good evaluation and left an empty folder."""
    out = tmp_path / "run"
    base = ["--episodes", "3", "--max-steps", "2", "--video", "2", "--workers", workers, "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["eval", "--policy", "eval_policies:GoalSeeker"] + base) == 0
    before = _files(out)
    assert results.RESULTS_FILE in before and len([name for name in before if name.endswith(".mp4")]) == 2
    with pytest.raises(RuntimeError, match="failed at step 0"):
        cli.main(["eval", "--policy", "eval_policies:InvalidAction"] + base)
    assert _files(out) == before and sorted(p.name for p in out.iterdir()) == sorted(
        [results.RESULTS_FILE, results.EPISODES_JSON, results.EPISODES_CSV, results.TABLE_FILE, "videos"])
    fresh = tmp_path / "fresh"   # a first run that fails leaves no folder behind
    with pytest.raises(RuntimeError, match="failed at step 0"):
        cli.main(["eval", "--policy", "eval_policies:InvalidAction"] + base[:-1] + [str(fresh)])
    assert not fresh.exists()


def test_an_interrupted_rerun_leaves_the_evaluation_before_it_whole(tmp_path, monkeypatch):
    from mjsocial import video

    out = tmp_path / "run"
    base = ["eval", "--policy", "eval_policies:GoalSeeker", "--episodes", "2", "--max-steps", "2", "--video", "2",
            "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(base) == 0
    before = _files(out)
    recorded = []
    real_close = video.VideoWriter.close

    def close_then_interrupt(self):   # Ctrl-C once the rerun's first video is written
        recorded.append(real_close(self))
        raise KeyboardInterrupt

    monkeypatch.setattr(video.VideoWriter, "close", close_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        cli.main(base + ["--seed", "5"])
    assert len(recorded) == 1 and not recorded[0].exists()   # it was staged, and the staging removed
    assert _files(out) == before and not [p for p in out.iterdir() if p.name.startswith(".")]


def _running(pid: int) -> bool:
    """A live process, not a zombie waiting for its (gone) parent to reap it."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _spawned_children(pid: int) -> list[int]:
    listed = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    children = []
    for child in map(int, listed.split()):
        with contextlib.suppress(FileNotFoundError), open(f"/proc/{child}/cmdline") as cmdline:
            if "spawn_main" in cmdline.read():
                children.append(child)
    return children


def test_workers_exit_when_their_parent_is_killed(tmp_path):
    """Spawned workers used to compute on, for no one, after their parent was killed (e.g. OOM)."""
    code = ("import sys; sys.path[:0] = sys.argv[1:]; from mjsocial import cli; "
            "cli.main(['eval', '--policy', 'eval_policies:Slow', '--episodes', '4', '--workers', '2', "
            f"'--out', {str(tmp_path / 'run')!r}])")
    parent = subprocess.Popen([sys.executable, "-c", code, os.path.dirname(__file__)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(workers := _spawned_children(parent.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(workers) == 2, "the evaluation did not start its two workers"
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 15
    while any(map(_running, workers)) and time.monotonic() < deadline:
        time.sleep(0.2)
    alive = [pid for pid in workers if _running(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert alive == []


def test_a_video_that_cannot_be_written_is_not_blamed_on_the_policy(tmp_path, capsys, monkeypatch):
    import errno

    from mjsocial import video

    def disk_full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(video.VideoWriter, "add", disk_full)
    argv = BASE[:-2] + ["--max-steps", "2", "--video", "1", "--out", str(tmp_path / "run")]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err.strip().endswith("mjsocial: error: [Errno 28] No space left on device")
