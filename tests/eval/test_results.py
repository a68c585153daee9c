"""Results files (results.json, per-episode CSV/JSON, table) and the leaderboard (Markdown, PNG)."""

import csv
import dataclasses
import importlib.metadata
import json
import platform
import re
import shutil
import subprocess
from pathlib import Path

import mediapy
import mujoco
import numpy as np
import pytest
from eval_policies import __file__ as eval_policies_file

import mjsocial
import mjsocial.paths
from eval import leaderboard, results, runner
from mjsocial.metrics import PROTOCOLS

SPEC = runner.EvalSpec(policy="eval_policies:GoalSeeker", split="val", protocol="falcon", seed=3, max_steps=8)


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    """(directory, results dict, rows) of a three-episode evaluation."""
    keys, config = runner.select_episodes(SPEC, 3)
    rows = runner.evaluate(SPEC, keys, progress=False)
    summary = results.make_results(SPEC, config, runner.policy_info(SPEC.policy), rows, command="mjsocial eval ...",
                                   workers=1, wall_s=1.0)
    out = results.write_results(tmp_path_factory.mktemp("eval"), summary, rows)
    return out, summary, rows, config


def test_results_json_names_everything_needed_to_reproduce_a_row(evaluation):
    out, _, _, config = evaluation
    saved = json.loads((out / results.RESULTS_FILE).read_text())
    assert saved["mjsocial_version"] == mjsocial.__version__
    assert saved["command"] == "mjsocial eval ..."
    assert saved["seed"] == 3
    assert saved["policy"] == {"spec": SPEC.policy, "name": "goal_seeker", "kind": "python", "privileged": False,
                               "checkpoint_sha256": None, "module_file": str(Path(eval_policies_file).resolve()),
                               "module_sha256": runner.sha256_file(eval_policies_file)}
    assert saved["protocol"] == json.loads(json.dumps(dataclasses.asdict(PROTOCOLS["falcon"])))
    assert saved["task"]["name"] == "all"
    assert saved["task"]["config"] == json.loads(json.dumps(dataclasses.asdict(config)))
    assert saved["task"]["config"]["protocol"] == "falcon" and saved["task"]["config"]["max_steps"] == 8
    data_dir, split = SPEC.data_location()
    assert saved["split"]["name"] == "val" and saved["split"]["data_dir"] == str(data_dir)
    files = saved["split"]["episode_files"]
    assert "val.json.gz" in files and len(files) == 4
    scenes = {row["scene_id"] for row in evaluation[2]}
    assert sorted(saved["split"]["scenes"]) == sorted(scenes)
    for name, digest in saved["split"]["scenes"].items():
        assert digest == runner.sha256_file(data_dir / "scenes" / name / "scene.json")
    for name, digest in files.items():
        assert digest == runner.sha256_file(data_dir / split / name)
    assert saved["summary"]["num_episodes"] == 3 and saved["summary"]["seed"] == 3
    for key, _ in results.MAIN_METRICS:
        assert set(saved["summary"]["metrics"][key]) == {"mean", "ci_low", "ci_high", "n", "interval"}


def test_results_json_names_the_code_and_stack(evaluation):
    """mjsocial_version is 0.1.0 on every commit: results.json also records the git commit of the checkout,
    the package versions and the robot MJCF's hashes, so two results can be told apart by what ran them."""
    versions = json.loads((evaluation[0] / results.RESULTS_FILE).read_text())["versions"]
    assert versions["python"] == platform.python_version()
    for name in ("mujoco", "dm_control", "numpy", "scipy", "numba"):
        assert versions[name] == importlib.metadata.version(name)
    assert versions["mujoco"] == mujoco.__version__
    assert "torch" in versions and versions["torch"] == results.package_version("torch")
    package = Path(mjsocial.__file__).resolve().parent
    head = subprocess.run(["git", "-C", str(package), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:   # the tests run from a checkout
        assert versions["git_commit"] == head.stdout.strip()
        assert isinstance(versions["git_uncommitted_changes"], bool)
    robot = mjsocial.paths.assets_dir() / "robot"
    assert versions["robot_mjcf_sha256"] == {p.name: runner.sha256_file(p) for p in sorted(robot.glob("*.xml"))}
    assert {"diffdrive.xml", "planar.xml"} <= set(versions["robot_mjcf_sha256"])


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_git_state_is_none_outside_a_checkout_or_without_git(tmp_path, monkeypatch):
    unknown = {"git_commit": None, "git_uncommitted_changes": None}
    assert results.git_state(tmp_path) == unknown
    assert results.git_state(tmp_path / "missing") == unknown
    untracked = tmp_path / "repo" / "pkg"   # a package directory inside a repository that does not track it
    untracked.mkdir(parents=True)
    (untracked / "__init__.py").write_text("")
    subprocess.run(["git", "init", "-q", str(tmp_path / "repo")], check=True)
    assert results.git_state(untracked) == unknown
    subprocess.run(["git", "-C", str(untracked), "add", "__init__.py"], check=True)
    subprocess.run(["git", "-C", str(untracked), "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x"],
                   check=True)
    state = results.git_state(untracked)
    assert len(state["git_commit"]) == 40 and state["git_uncommitted_changes"] is False
    (untracked / "__init__.py").write_text("x = 1\n")
    (untracked / "output.txt").write_text("untracked files do not count\n")
    assert results.git_state(untracked) == {**state, "git_uncommitted_changes": True}
    monkeypatch.setenv("PATH", str(tmp_path / "no_git_here"))
    assert results.git_state(untracked) == unknown
    assert results.stack_versions()["git_commit"] is None


def test_the_same_command_writes_the_same_results_but_for_its_timings(evaluation):
    """No timestamps: a rerun differs only in ``run`` (and ``command``, ``run.workers`` for other --workers)."""
    _, first, _, _ = evaluation
    keys, config = runner.select_episodes(SPEC, 3)
    rows = runner.evaluate(SPEC, keys, progress=False)
    again = results.make_results(SPEC, config, runner.policy_info(SPEC.policy), rows, command="mjsocial eval ...",
                                 workers=1, wall_s=2.5)
    assert again["run"] != first["run"]
    assert json.dumps({**again, "run": None}, indent=1) == json.dumps({**first, "run": None}, indent=1)


def test_per_episode_files_hold_the_rows(evaluation):
    out, _, rows, _ = evaluation
    assert json.loads((out / results.EPISODES_JSON).read_text()) == rows
    with open(out / results.EPISODES_CSV, newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["episode_id"] for r in table] == [r["episode_id"] for r in rows]
    assert list(table[0]) == list(rows[0])
    for csv_row, row in zip(table, rows):
        assert float(csv_row["spl"]) == row["spl"]
        assert csv_row["time_to_collision"] == ("" if row["time_to_collision"] is None
                                                else repr(row["time_to_collision"]))


def test_table_has_the_paper_columns_and_the_extras(evaluation):
    out, summary, _, _ = evaluation
    table = (out / results.TABLE_FILE).read_text()
    assert table.strip() == results.format_table(summary)
    header = table.splitlines()
    assert "protocol falcon" in header[0] and "3 episodes" in header[0]
    assert header[1] == ("mean [95 % CI: Wilson score for SR, H-Coll, static collision rate, timeout rate; "
                         "percentile bootstrap for the rest], fractions as in the seed paper")
    assert header[3].split() == ["SR", "SPL", "PSC", "H-Coll", "Total"]
    total = summary["summary"]["metrics"]["total"]
    assert f"{total['mean']:.4f} [{total['ci_low']:.4f}, {total['ci_high']:.4f}]" in header[4]
    for _, label, _ in results.EXTRA_METRICS:
        assert label in table
    # Every metric of results.json is printed: max_jerk was left out of the table.
    printed = {key for key, _ in results.MAIN_METRICS} | {key for key, _, _ in results.EXTRA_METRICS}
    assert printed == set(summary["summary"]["metrics"])


def test_read_results_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results.json"):
        results.read_results(tmp_path)
    document = {"format": results.RESULTS_FORMAT, "policy": {"name": "x"}}
    (tmp_path / results.RESULTS_FILE).write_text(json.dumps(document))
    with pytest.raises(ValueError, match="missing field 'protocol.name'"):
        results.read_results(tmp_path)
    (tmp_path / results.RESULTS_FILE).write_bytes(b"\xff\xfe{")
    with pytest.raises(ValueError, match="results.json: not valid JSON"):
        results.read_results(tmp_path)
    (tmp_path / results.RESULTS_FILE).write_text('{"format": 1, "format": %d}' % results.RESULTS_FORMAT)
    with pytest.raises(ValueError, match="results.json: not valid JSON \\(key 'format' appears twice"):
        results.read_results(tmp_path)


def _set(dotted, value):
    def edit(document):
        *parents, key = dotted.split(".")
        for parent in parents:
            document = document[parent]
        document[key] = value
    return edit


# A hand-edited or truncated results.json: each error names the file and the field, instead of a
# TypeError/KeyError from the leaderboard's arithmetic.
BAD_RESULTS = {
    "null mean": (_set("summary.metrics.success.mean", None),
                  "'summary.metrics.success.mean': expected a finite number"),
    "text bound": (_set("summary.metrics.total.ci_high", "0.9"), "'summary.metrics.total.ci_high'"),
    "NaN mean": (_set("summary.metrics.spl.mean", float("nan")), "'summary.metrics.spl.mean'"),
    "400-digit mean": (_set("summary.metrics.spl.mean", 10**400), "'summary.metrics.spl.mean': expected a finite"),
    "no metric": (lambda d: d["summary"]["metrics"].pop("psc"), "missing field 'summary.metrics.psc.mean'"),
    "metrics a list": (_set("summary.metrics", []), "'summary.metrics': expected an object"),
    "policy a string": (_set("policy", "orca"), "'policy': expected an object"),
    "zero episodes": (_set("summary.num_episodes", 0), "'summary.num_episodes': expected an integer >= 1"),
    "bool episodes": (_set("summary.num_episodes", True), "'summary.num_episodes': expected int"),
    "config a list": (_set("task.config", []), "'task.config': expected dict"),
    "versions a list": (_set("versions", []), "'versions': expected dict"),
    "hash a number": (_set("split.episode_files", {"val.json.gz": 3}), "'split.episode_files.val.json.gz'"),
    "empty object": (lambda d: d.clear(), "missing field 'format'"),
    # Out of range: a percentage would rank first and be clipped in the chart; swapped bounds would pass as an interval.
    "percentage": (_set("summary.metrics.success.mean", 65.6),
                   "'summary.metrics.success.mean': expected a fraction in [0, 1], got 65.6"),
    "negative bound": (_set("summary.metrics.human_collision.ci_low", -0.1),
                       "'summary.metrics.human_collision.ci_low': expected a fraction in [0, 1], got -0.1"),
    "bound above 1": (_set("summary.metrics.total.ci_high", 1.5),
                      "'summary.metrics.total.ci_high': expected a fraction"),
    "swapped bounds": (_set("summary.metrics.spl.ci_low", 1.0),
                       "fields 'summary.metrics.spl': expected ci_low <= mean <= ci_high, got ci_low 1.0, mean 0."),
    "mean outside": (_set("summary.metrics.psc.mean", 0.1),
                     "'summary.metrics.psc': expected ci_low <= mean <= ci_high"),
    "format 99": (_set("format", 99), "field 'format': expected 1 (the results format this mjsocial reads), got 99"),
    "format text": (_set("format", "one"), "field 'format': expected int, got 'one'"),
    "format true": (_set("format", True), "field 'format': expected int, got True"),
    "no format": (lambda d: d.pop("format"), "missing field 'format'"),
}


@pytest.mark.parametrize("case", sorted(BAD_RESULTS))
def test_read_results_names_the_bad_field(tmp_path, case):
    edit, message = BAD_RESULTS[case]
    directory = _fake_results(tmp_path, "p", 0.5)
    file = directory / results.RESULTS_FILE
    document = json.loads(file.read_text())
    results.read_results(directory)  # the unedited file reads
    edit(document)
    file.write_text(json.dumps(document))
    with pytest.raises(ValueError, match=re.escape(f"{file}: ") + ".*" + re.escape(message)):
        leaderboard.entry_from_results(directory)


# -- leaderboard ----------------------------------------------------------------------------------------

def _fake_results(root, name, success, protocol="robosense", config=None, files=None, count=4, scenes=None,
                  versions=None):
    """An evaluation directory of ``count`` episodes, a share ``success`` of the first count - 1 successes
    (SPL 0.5, PSC 0.8) and the others failures with a collision; ``scenes``: {scene: hash} of the scenes
    that ran (none listed by default); ``versions``: the versions block (none by default, as results.json
    had before it)."""
    successes = round(success * (count - 1))
    episodes = [{"success": s, "spl": 0.5 * s, "psc": 0.8, "human_collision": 1.0 - s}
                for s in [1.0] * successes + [0.0] * (count - successes)]
    summary = {"format": results.RESULTS_FORMAT, "policy": {"name": name}, "protocol": {"name": protocol},
               "task": {"name": "all", "config": {"humans": True, "max_steps": 500, **(config or {})}},
               "split": {"name": "val", "episode_files": files or {"content/a.json.gz": "aa"}, "scenes": scenes or {}},
               "seed": 0, "mjsocial_version": "0.1.0", "summary": results.summarize(episodes)}
    if versions is not None:
        summary["versions"] = versions
    directory = root / name
    directory.mkdir()
    (directory / results.RESULTS_FILE).write_text(json.dumps(summary))
    return directory


STACK = {"python": "3.11.7", "mujoco": "4.0.1", "dm_control": "1.0.52", "numpy": "2.4.6", "scipy": "1.17.1",
         "numba": "0.68.1", "torch": None, "git_commit": "a" * 40, "git_uncommitted_changes": False,
         "robot_mjcf_sha256": {"diffdrive.xml": "d1", "planar.xml": "p1"}}


def test_compare_notes_rows_run_on_another_stack_or_commit(tmp_path):
    """mjsocial_version is the same on every commit: rows from other code or another MuJoCo got no note."""
    alike = [_fake_results(tmp_path, "a", 1.0, versions=STACK), _fake_results(tmp_path, "b", 0.0, versions=STACK)]
    assert "Note:" not in leaderboard.compare(alike)
    other = _fake_results(tmp_path, "other", 0.5, versions={
        **STACK, "mujoco": "3.3.0", "dm_control": "1.0.30", "git_commit": "b" * 40, "git_uncommitted_changes": True,
        "robot_mjcf_sha256": {"diffdrive.xml": "d2", "planar.xml": "p1"}})
    board = leaderboard.compare(alike + [other])
    assert "ran with different mujoco versions (3.3.0, 4.0.1): the physics may differ" in board
    assert "ran with different dm_control versions (1.0.30, 1.0.52)" in board
    assert (f"ran from different mjsocial code (commit {'a' * 12}, commit {'b' * 12} with uncommitted changes)"
            in board)
    assert "ran with different robot models" in board
    # A results.json written before the versions block reads, and its stack is unknown.
    old = _fake_results(tmp_path, "old", 1.0)
    assert "versions" not in json.loads((old / results.RESULTS_FILE).read_text())
    assert leaderboard.entry_from_results(old).stack == {}
    board = leaderboard.compare([alike[0], old])
    assert ("Note: the results of old record no code or stack versions (written before results.json had them): "
            "whether they ran the same code, mujoco and robot as the other rows is unknown.") in board
    assert "Note: the measured rows ran" not in board
    wheel = _fake_results(tmp_path, "wheel", 0.5, versions={**STACK, "git_commit": None,
                                                             "git_uncommitted_changes": None})
    assert f"different mjsocial code (commit {'a' * 12}, unknown commit)" in leaderboard.compare([alike[0], wheel])
    assert "Note: the measured rows ran" not in leaderboard.compare([old, _fake_results(tmp_path, "old2", 0.0)])


def test_compare_ranks_by_total_and_marks_reference_rows(tmp_path):
    dirs = [_fake_results(tmp_path, "weak", 0.0), _fake_results(tmp_path, "strong", 1.0),
            _fake_results(tmp_path, "falcon_proto", 1.0, protocol="falcon")]
    board = leaderboard.compare(dirs, out=tmp_path / "board", reference=True)
    rows = [line.split(" | ") for line in board.splitlines() if line.startswith("| ") and "---" not in line][1:]
    totals = [float(r[6].split()[0]) for r in rows]
    assert totals == sorted(totals, reverse=True)
    names = [r[1] for r in rows]
    assert names.index("falcon_proto") < names.index("weak") and names.index("strong") < names.index("weak")
    reference = [r for r in rows if r[0] == "| †"]
    assert len(reference) == len(leaderboard.REFERENCE_ROWS)
    assert all(r[1].endswith("†") and "Social-HM3D in Habitat, not here" in r[-1] for r in reference)
    assert any(r[1] == "Falcon (baseline) †" and r[6] == "0.6248" for r in reference)
    assert [r[0] for r in rows if r[0] != "| †"] == ["| 1", "| 2", "| 3"]
    assert "measured on Social-HM3D in Habitat, not here" in board
    assert "differ in protocol (falcon, robosense)" in board
    assert (tmp_path / "board" / leaderboard.MARKDOWN_FILE).read_text().strip() == board

    image = mediapy.read_image(tmp_path / "board" / leaderboard.PNG_FILE)
    assert image.shape == leaderboard.chart_shape(len(dirs) + len(leaderboard.REFERENCE_ROWS))
    assert image.shape[1] == leaderboard.LEFT + 7 * leaderboard.GROUP_WIDTH + leaderboard.RIGHT
    sr_colour = np.array(leaderboard.BAR_COLOURS[0])
    assert (image == sr_colour).all(axis=-1).any()  # a measured SR bar, drawn full colour


def test_compare_without_reference_has_no_reference_rows(tmp_path):
    board = leaderboard.compare([_fake_results(tmp_path, "only", 1.0)])
    assert "†" not in board and "| 1 | only |" in board
    with pytest.raises(FileNotFoundError, match="nowhere: no such file or directory"):
        leaderboard.compare([tmp_path / "nowhere"])


def test_small_evaluations_have_rate_intervals_of_nonzero_width(tmp_path):
    """6 episodes, all successes, printed SR 1.0000 [1.0000, 1.0000] (a bootstrap of six 1s); the Wilson
    interval is [0.6097, 1.0000], and the leaderboard's legend says which intervals are Wilson's."""
    rows = [{"scene_id": "s", "episode_id": str(i), "policy_seed": 0, "humans": 0, "success": 1.0, "spl": 0.9,
             "psc": 1.0, "human_collision": 0.0} for i in range(6)]
    metrics = results.summarize(rows)["metrics"]
    assert results._cell(metrics["success"]) == "1.0000 [0.6097, 1.0000]"
    assert results._cell(metrics["human_collision"]) == "0.0000 [0.0000, 0.3903]"
    assert results._cell(metrics["spl"]) == "0.9000 [0.9000, 0.9000]"   # continuous: the bootstrap, as before
    board = leaderboard.compare([_fake_results(tmp_path, "a", 1.0)])
    assert ("mean [95 % CI: Wilson score for SR, H-Coll; percentile bootstrap for SPL, PSC, Total], fractions "
            "as in the seed paper") in board


def test_results_written_before_wilson_intervals_still_compare(tmp_path):
    """A results.json without the metrics' ``interval`` (all bootstrap then) reads, and ranked beside a new
    one gets a note that its SR and H-Coll intervals are of another kind."""
    old = _fake_results(tmp_path, "old", 1.0)
    document = json.loads((old / results.RESULTS_FILE).read_text())
    for stat in document["summary"]["metrics"].values():
        del stat["interval"]
    (old / results.RESULTS_FILE).write_text(json.dumps(document))
    assert "mean [95 % bootstrap CI]" in leaderboard.compare([old])
    board = leaderboard.compare([old, _fake_results(tmp_path, "new", 1.0)])
    assert "Note: the measured rows' intervals of SR, H-Coll are of different kinds" in board
    assert "; mean [95 % CI], fractions" in board


def test_compare_refuses_the_same_evaluation_twice(tmp_path):
    """``run``, ``run/`` and ``run/results.json`` are one evaluation: it was ranked 1, 2 and 3."""
    run = _fake_results(tmp_path, "run", 1.0)
    (tmp_path / "link").symlink_to(run)
    pairs = [(run, f"{run}/"), (run, run / results.RESULTS_FILE), (f"{run}/", tmp_path / "link")]
    for k, (first, second) in enumerate(pairs):
        with pytest.raises(ValueError, match=re.escape(f"{first} and {second} are the same evaluation "
                                                       f"({(run / results.RESULTS_FILE).resolve()})")):
            leaderboard.compare([first, _fake_results(tmp_path, f"other{k}", 0.5), second])
    assert "| 1 | run |" in leaderboard.compare([run, tmp_path / "other0"])


def test_run_figures_and_interval_cells(evaluation):
    """3 episodes in 1.0 s on 1 worker are 3 episodes/s; a table cell reads "mean [low, high]"."""
    _, summary, _, _ = evaluation
    assert summary["run"] == {"workers": 1, "wall_s": 1.0, "episodes_per_s": 3.0}
    success = results.summarize([{"success": s, "spl": 0.5 * s, "psc": 0.8, "human_collision": 1.0 - s}
                                 for s in (1, 0, 1, 0, 1, 0)])["metrics"]["success"]
    assert success["ci_low"] < success["mean"] < success["ci_high"]
    assert results._cell(success) == f"{success['mean']:.4f} [{success['ci_low']:.4f}, {success['ci_high']:.4f}]"



def test_compare_notes_every_way_the_rows_were_not_measured_alike(tmp_path):
    """Rows alike but for the people, the step limit, the episode files or the count each get a note;
    rows measured alike get none."""
    alike = [_fake_results(tmp_path, "a", 1.0), _fake_results(tmp_path, "b", 0.0)]
    assert "Note:" not in leaderboard.compare(alike)
    cached = _fake_results(tmp_path, "cached", 1.0, config={"scene_cache_size": 1})   # changes no result
    assert "Note:" not in leaderboard.compare(alike + [cached])
    board = leaderboard.compare(alike + [
        _fake_results(tmp_path, "no_people", 1.0, config={"humans": False, "max_steps": 40}),
        _fake_results(tmp_path, "other_files", 1.0, files={"content/a.json.gz": "bb"}, count=6)])
    assert "differ in the task setting humans (false, true)" in board
    assert "differ in the task setting max_steps (40, 500)" in board
    assert "ran on different episode files" in board
    assert "differ in episode count (4, 6)" in board


def test_compare_tells_other_episode_files_from_other_scene_builds(tmp_path):
    """Two runs of one split with other --episodes list other scenes in split.scenes: that is a different
    episode selection (noted as the count), not different files or scenes, as the note hashed together
    said. A scene both ran in with another hash is a different build; other episode files their own note."""
    board = leaderboard.compare([_fake_results(tmp_path, "few", 1.0, count=2, scenes={"s0": "h0"}),
                                 _fake_results(tmp_path, "many", 0.0, count=6, scenes={"s0": "h0", "s1": "h1"})])
    assert "differ in episode count (2, 6)" in board
    assert "episode files" not in board and "scene" not in board.split("H-Coll: lower is better.")[1]
    board = leaderboard.compare([tmp_path / "few", tmp_path / "many",
                                 _fake_results(tmp_path, "rebuilt", 0.5, count=6, scenes={"s0": "h0", "s1": "new"})])
    assert "ran in different builds of the scene(s) s1 (their scene.json hashes" in board
    assert "episode files" not in board
    board = leaderboard.compare([tmp_path / "few", _fake_results(tmp_path, "other", 0.5, count=2, scenes={"s0": "h0"},
                                                                 files={"content/a.json.gz": "bb"})])
    assert "ran on different episode files (their hashes in results.json differ)" in board
    assert "different builds" not in board

def _board_entry(name, total, low, high):
    return leaderboard.Entry(name, {k: (total, low, high) for k, _ in results.MAIN_METRICS},
                             "robosense", "all", "val", 4, "x")


def test_ties_rank_by_name_and_the_chart_by_rank_with_whiskers():
    b, a, c = _board_entry("b", 0.5, 0.2, 0.8), _board_entry("a", 0.5, 0.2, 0.8), _board_entry("c", 0.9, 0.7, 1.0)
    assert [e.name for e in leaderboard.ranked([b, a, c])] == ["c", "a", "b"]
    assert np.array_equal(leaderboard.bar_chart([a, c]), leaderboard.bar_chart([c, a]))
    image = leaderboard.bar_chart([c])
    column = leaderboard.LEFT + leaderboard.GROUP_GAP // 2 + leaderboard.BAR_WIDTH // 2   # the SR bar's whisker
    middle = (leaderboard._y(1.0) + leaderboard._y(0.7)) // 2
    assert tuple(image[middle, column]) == leaderboard.WHISKER


def test_the_chart_draws_fractions_and_clips_nothing():
    """`read_results` refuses values outside [0, 1], so the chart has no clipping to hide one behind."""
    assert leaderboard._y(0.0) - leaderboard._y(1.0) == leaderboard.PLOT_HEIGHT
    with pytest.raises(AssertionError, match="outside"):
        leaderboard.bar_chart([_board_entry("percent", 65.6, None, None)])


def _board_rows(board):
    return [line.split(" | ") for line in board.splitlines() if line.startswith("| ") and "---" not in line][1:]


def test_reference_rows_totals_agree_with_their_sr_spl_psc(tmp_path):
    """Each published row's Total is 0.4 SR + 0.3 SPL + 0.3 PSC up to the paper's 4-digit rounding, so a
    mistyped SR, SPL or PSC shows; the Falcon baseline is the paper's SR 0.54 row."""
    board = leaderboard.compare([_fake_results(tmp_path, "only", 1.0)], reference=True)
    reference = [r for r in _board_rows(board) if r[0] == "| †"]
    assert len(reference) == 4
    for row in reference:
        sr, spl, psc, hcoll, total = (float(c) for c in row[2:7])
        assert total == pytest.approx(0.4 * sr + 0.3 * spl + 0.3 * psc, abs=2e-4), row[1]
        assert 0.0 < hcoll < 1.0
    falcon = next(r for r in reference if r[1] == "Falcon (baseline) †")
    assert float(falcon[2]) == 0.54 and "rank 16" in falcon[9]


def test_reference_rows_add_no_mismatch_notes(tmp_path):
    """The published rows differ from ours in task and split by construction; the notes compare only the
    measured rows."""
    alike = [_fake_results(tmp_path, "a", 1.0), _fake_results(tmp_path, "b", 0.0)]
    board = leaderboard.compare(alike, reference=True)
    assert "†" in board and "Note:" not in board


def test_reference_rows_of_another_protocol_get_a_note(tmp_path):
    """The seed paper's rows are robosense; ranked among falcon rows they had only the generic † note."""
    robosense = leaderboard.compare([_fake_results(tmp_path, "rob", 1.0)], reference=True)
    assert "protocol" not in robosense.split("H-Coll: lower is better.")[1]
    board = leaderboard.compare([_fake_results(tmp_path, "fal", 1.0, protocol="falcon")], reference=True)
    assert ("Note: the reference rows (†) were scored under the robosense protocol, measured rows here under "
            "falcon: success and PSC are defined differently") in board
    assert "protocol" not in leaderboard.compare([tmp_path / "fal"]).split("H-Coll: lower is better.")[1]
    mixed = leaderboard.compare([tmp_path / "rob", tmp_path / "fal"], reference=True)
    assert "differ in protocol (falcon, robosense)" in mixed and "measured rows here under falcon:" in mixed


def test_rows_of_different_splits_get_a_note():
    def entry(name, split):
        return leaderboard.Entry(name, {k: (0.5, 0.4, 0.6) for k, _ in results.MAIN_METRICS}, "robosense", "all",
                                 split, 4, "x")

    assert "Note:" not in leaderboard.markdown_table([entry("a", "val"), entry("b", "val")])
    board = leaderboard.markdown_table([entry("a", "val"), entry("b", "test")])
    assert "differ in split (test, val)" in board


def test_reference_bars_are_pale_and_measured_bars_full_colour():
    measured = _board_entry("ours", 0.8, 0.7, 0.9)
    reference = dataclasses.replace(_board_entry("theirs", 0.8, None, None), reference=True)
    sr = np.array(leaderboard.BAR_COLOURS[0])
    # A pixel inside the first group's SR bar, left of its whisker.
    row = (leaderboard._y(0.8) + leaderboard._y(0.0)) // 2
    column = leaderboard.LEFT + leaderboard.GROUP_GAP // 2 + 1
    assert np.array_equal(leaderboard.bar_chart([measured])[row, column], sr)
    image = leaderboard.bar_chart([reference])
    pixel = image[row, column].astype(int)
    assert np.all(pixel - sr >= 0.5 * (255 - sr)) and np.all(pixel < 255), pixel   # over halfway to white, not white
    assert not (image[leaderboard.TOP:] == sr).all(axis=-1).any()   # only the legend (above the plot) is full colour


def test_an_extra_without_an_interval_prints_its_mean(evaluation):
    """`aggregate` gives no interval for a metric no bootstrap resample drew; the table printed None."""
    import copy

    _, summary, _, _ = evaluation
    edited = copy.deepcopy(summary)
    edited["summary"]["metrics"]["time_to_collision"] = {"mean": 2.5, "ci_low": None, "ci_high": None, "n": 1}
    table = results.format_table(edited).splitlines()
    line = next(line for line in table if line.startswith("time to human collision"))
    assert "2.50 [n/a]" in line and "n=1" in line


def test_rows_of_different_seeds_or_versions_get_a_note_and_a_pipe_stays_in_its_cell():
    a = _board_entry("a", 0.5, 0.4, 0.6)
    assert "Note:" not in leaderboard.markdown_table([a, dataclasses.replace(a, name="b")])
    board = leaderboard.markdown_table([dataclasses.replace(a, seed=0, version="0.1.0"),
                                        dataclasses.replace(a, name="ppo | lr=3e-4", seed=3, version="0.0.1")])
    assert "differ in seed (0, 3): the people's speeds, pauses and ORCA nudges differ" in board
    assert "come from different mjsocial versions (0.0.1, 0.1.0)" in board
    header, rule, *rows = [line for line in board.splitlines() if line.startswith("|")]
    cells = [len(line.replace("\\|", "").split("|")) for line in (header, rule, *rows)]
    assert len(set(cells)) == 1 and "ppo \\| lr=3e-4" in board


def test_entries_read_their_seed_and_version_from_results(tmp_path):
    entry = leaderboard.entry_from_results(_fake_results(tmp_path, "a", 1.0))
    assert (entry.seed, entry.version) == (0, "0.1.0")


def test_privileged_baselines_are_marked_with_a_note(tmp_path):
    """The oracle and ORCA read the simulator: ranked among policies that see only depth and GPS+compass,
    they read as competitors without the mark."""
    plain = _fake_results(tmp_path, "ppo", 0.5)
    oracle = _fake_results(tmp_path, "oracle", 1.0)
    document = json.loads((oracle / results.RESULTS_FILE).read_text())
    document["policy"]["privileged"] = True
    (oracle / results.RESULTS_FILE).write_text(json.dumps(document))
    assert "‡" not in leaderboard.compare([plain])
    board = leaderboard.compare([plain, oracle])
    assert "| 1 | oracle ‡ |" in board and "| 2 | ppo |" in board
    assert leaderboard.PRIVILEGED_NOTE in board
