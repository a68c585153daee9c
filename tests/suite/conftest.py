"""Suite tests: make the shared drivers (`suite_helpers.py`) importable under importlib mode."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))  # for `import suite_helpers`
