"""Metric tests: make the hand-made records (`metric_records.py`) importable under importlib mode."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))  # for `import metric_records`
