"""Fixtures for the evaluation tests: a tiny seeded policy (`eval_policies`) importable in spawned workers."""

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
# On sys.path for `--policy eval_policies:GoalSeeker`; spawned workers inherit the parent's sys.path.
sys.path.insert(0, os.path.dirname(__file__))
