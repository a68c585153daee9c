"""Robot tests: make the shared flat-world helpers (`robot_world.py`) importable under importlib mode."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))  # for `import robot_world`
