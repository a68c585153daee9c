"""The evaluation runner: per-episode seeding, worker and order independence, videos, policy specs, splits."""

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import pytest

from eval import runner
from eval.policy import episode_seed
from mjsocial.suite.scenes import DEFAULT_DATA_DIR

SPEC = runner.EvalSpec(policy="eval_policies:GoalSeeker", split="val", max_steps=12)


@pytest.fixture(scope="module")
def keys():
    """Four episodes from all three val scenes."""
    all_keys, _ = runner.select_episodes(SPEC)
    return [all_keys[i] for i in (0, 1, 10, 20)]


@pytest.fixture(scope="module")
def rows(keys):
    return runner.evaluate(SPEC, keys, workers=1, progress=False)


def test_rows_follow_the_episodes_and_carry_their_seeds(rows, keys):
    assert [(r["scene_id"], r["episode_id"]) for r in rows] == keys
    for row in rows:
        assert row["policy_seed"] == episode_seed(SPEC.seed, row["scene_id"], row["episode_id"])
        assert row["episode_length"] <= SPEC.max_steps
        assert {"success", "spl", "psc", "human_collision", "total", "return"} <= set(row)


def test_one_and_two_workers_give_bit_identical_rows(rows, keys):
    assert json.dumps(runner.evaluate(SPEC, keys, workers=2, progress=False)) == json.dumps(rows)


def test_a_checkpoint_format_declared_as_an_entry_point_loads_in_spawned_workers(rows, keys, tmp_path, monkeypatch):
    """CHECKPOINT_LOADERS entries made at run time vanish in spawned workers; an installed package's entry
    point (here a dist-info on sys.path, which spawned workers inherit) is found in every process."""
    site = tmp_path / "site"
    (site / "ckpt_format-0.1.dist-info").mkdir(parents=True)
    (site / "ckpt_format-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: ckpt-format\n"
                                                                 "Version: 0.1\n")
    (site / "ckpt_format-0.1.dist-info" / "entry_points.txt").write_text(
        f"[{runner.CHECKPOINT_LOADER_GROUP}]\n.ckpt = ckpt_format:load\n")
    (site / "ckpt_format.py").write_text(
        "from eval_policies import GoalSeeker\n"
        "def load(path, seed):\n"
        "    assert path.read_bytes() == b'weights', path\n"
        "    return GoalSeeker(seed)\n")
    monkeypatch.syspath_prepend(str(site))
    weights = tmp_path / "policy.ckpt"
    weights.write_bytes(b"weights")
    assert ".ckpt" not in runner.CHECKPOINT_LOADERS and runner.checkpoint_loader(".ckpt") is not None
    spec = dataclasses.replace(SPEC, policy=str(weights))
    got = runner.evaluate(spec, keys[:2], workers=2, progress=False)
    metrics = ("success", "spl", "psc", "return", "episode_length")
    assert [[row[m] for m in metrics] for row in got] == [[row[m] for m in metrics] for row in rows[:2]]
    with pytest.raises(ValueError, match=r"'.nope' is not a known checkpoint format \(known: .*\.ckpt"):
        runner.load_policy(str(weights.rename(tmp_path / "policy.nope")))
    monkeypatch.setitem(runner.CHECKPOINT_LOADERS, ".ckpt", lambda path, seed: None)
    with pytest.raises(ValueError, match=r"'.ckpt' is both registered .* and declared as the entry point "
                                         r"'ckpt_format:load'"):
        runner.checkpoint_loader(".ckpt")


def test_episode_order_changes_nothing(rows, keys):
    reversed_rows = runner.evaluate(SPEC, keys[::-1], workers=1, progress=False)
    assert json.dumps(reversed_rows[::-1]) == json.dumps(rows)


def test_seed_changes_the_policy_seeds(rows, keys):
    other = runner.evaluate(dataclasses.replace(SPEC, seed=1), keys[:1], progress=False)
    assert other[0]["policy_seed"] != rows[0]["policy_seed"]


def test_a_recorded_episode_has_the_same_metrics(rows, keys, tmp_path):
    recorded = runner.evaluate(SPEC, keys[:1], video=1, video_dir=tmp_path, progress=False)
    assert json.dumps(recorded) == json.dumps(rows[:1])
    scene_id, episode_id = keys[0]
    assert (tmp_path / f"{scene_id}_{episode_id}.mp4").stat().st_size > 0


def test_chunks_cover_the_episodes_in_order():
    assert runner._chunks(list(range(7)), 3) == [[0, 1, 2], [3, 4], [5, 6]]
    assert sum(runner._chunks(list(range(2)), 2), []) == [0, 1]


def test_bad_counts_are_errors():
    with pytest.raises(ValueError, match="--workers must be >= 1, got 0"):
        runner.evaluate(SPEC, [("s", "e")], workers=0, progress=False)
    with pytest.raises(ValueError, match="--episodes 31: split 'val' .* has only 30 episodes"):
        runner.select_episodes(SPEC, 31)


# -- policies -------------------------------------------------------------------------------------------

def test_policy_specs_resolve_and_bad_ones_are_errors(tmp_path, monkeypatch):
    assert runner.load_policy("eval_policies:GoalSeeker").name == "goal_seeker"
    assert runner.policy_info("random")["kind"] == "baseline"
    with pytest.raises(ValueError, match="unknown policy 'nope'.*random, forward, oracle, orca"):
        runner.load_policy("nope")
    weights = tmp_path / "policy.bin"
    weights.write_bytes(b"\0" * 8)
    with pytest.raises(ValueError, match=r"policy.bin: a file, but '.bin' is not a known checkpoint format"):
        runner.load_policy(str(weights))
    with pytest.raises(ValueError, match="cannot import 'Missing' from 'eval_policies'"):
        runner.load_policy("eval_policies:Missing")
    with pytest.raises(ValueError, match="returned object, not a Policy"):
        runner.load_policy("eval_policies:not_a_policy")

    import eval_policies

    # A policy module in the current directory, run through the `mjsocial` console script, whose sys.path
    # does not hold the current directory (python -m and pytest put it there as "").
    # Its factory imports a sibling module only when called, as a checkpoint unpickler would.
    (tmp_path / "policy_here.py").write_text("def make(seed):\n    import policy_sibling\n"
                                             "    return policy_sibling.make(seed)\n")
    (tmp_path / "policy_sibling.py").write_text("from eval_policies import GoalSeeker\n"
                                                "def make(seed):\n    return GoalSeeker(seed)\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert runner.load_policy("policy_here:make").name == "goal_seeker"
    assert sys.path[-1] == str(tmp_path)   # after the installed packages, which keep precedence

    monkeypatch.setitem(runner.CHECKPOINT_LOADERS, ".bin", lambda path, seed: eval_policies.GoalSeeker(seed))
    info = runner.policy_info(str(weights))
    assert info["kind"] == "checkpoint" and info["checkpoint_sha256"] == runner.sha256_file(weights)
    assert len(info["checkpoint_sha256"]) == 64


# -- splits ---------------------------------------------------------------------------------------------

def _split_dir(root: Path, *splits: str) -> Path:
    """A split directory like `mjsocial scenes build` writes, with the shipped scenes linked in."""
    root.mkdir()
    (root / "scenes").symlink_to(DEFAULT_DATA_DIR / "scenes")
    for split in splits:
        shutil.copytree(DEFAULT_DATA_DIR / split, root / split)
    return root


def test_a_split_directory_resolves_to_its_one_split(tmp_path):
    root = _split_dir(tmp_path / "built", "test")
    assert runner.resolve_split(str(root)) == (root, "test")
    assert runner.resolve_split("val") == (DEFAULT_DATA_DIR, "val")


def test_a_split_folder_itself_resolves_to_its_parent(tmp_path):
    """``--split DIR/val`` (the folder holding val.json.gz) took its content/ folder for a split."""
    root = _split_dir(tmp_path / "built", "test", "val")
    assert runner.resolve_split(str(root / "val")) == (root.resolve(), "val")
    assert runner.resolve_split(str(root / "val"), "val") == (root.resolve(), "val")
    with pytest.raises(ValueError, match="is the split folder 'val'.*--split-name 'test' does not apply"):
        runner.resolve_split(str(root / "val"), "test")
    # A linked split folder is its link's split, beside the link's scenes/ (resolving the link lost them)
    store = tmp_path / "store"
    (root / "val").rename(store)
    (root / "val").symlink_to(store)
    assert runner.resolve_split(str(root / "val") + "/") == (root, "val")


def test_only_folders_holding_their_split_file_are_splits(tmp_path):
    """A directory of split directories (``data/``, holding ``data/mine/val/...``) is not one split
    directory of several splits: nested episode files made it look like one."""
    data = tmp_path / "data"
    data.mkdir()
    _split_dir(data / "mine", "val")
    with pytest.raises(ValueError, match="data: no split folder with episodes"):
        runner.resolve_split(str(data))


def test_bad_splits_are_errors(tmp_path):
    empty = tmp_path / "empty"
    (empty / "val").mkdir(parents=True)
    with pytest.raises(ValueError, match="empty: no split folder with episodes"):
        runner.resolve_split(str(empty))
    with pytest.raises(ValueError, match="neither one of train, val, test nor a directory"):
        runner.resolve_split(str(tmp_path / "missing"))
    two = _split_dir(tmp_path / "two", "val", "test")
    with pytest.raises(ValueError, match="several splits with episodes \\(test, val\\); pick one with --split-name"):
        runner.resolve_split(str(two))
    assert runner.resolve_split(str(two), "val") == (two, "val")
    with pytest.raises(ValueError, match="no split folder 'train'"):
        runner.resolve_split(str(two), "train")


def test_a_count_selects_the_first_episodes():
    assert runner.select_episodes(SPEC, 3)[0] == runner.select_episodes(SPEC)[0][:3]


def test_rows_follow_the_humans_flag_and_sum_every_reward(keys):
    """``humans=False`` reaches the task; a row's return is the sum of every step's reward, the last
    included (stepped by hand here with the same policy and seed)."""
    from eval.policy import EpisodeContext

    first = keys[:1]
    [row] = runner.evaluate(SPEC, first, progress=False)
    assert row["humans"] > 0
    assert runner.evaluate(dataclasses.replace(SPEC, humans=False), first, progress=False)[0]["humans"] == 0
    env, policy = SPEC.make_env(first), runner.load_policy(SPEC.policy, SPEC.seed)
    timestep = env.reset()
    policy.reset(EpisodeContext(env, episode_seed(SPEC.seed, *first[0])))
    total = 0.0
    while not timestep.last():
        action = policy.act(timestep.observation)
        timestep = env.step(action[0] if isinstance(action, tuple) else action)
        total += float(timestep.reward)
    assert row["return"] == pytest.approx(total, abs=1e-12)
