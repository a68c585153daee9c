"""mjsocial: a physics-based social-navigation benchmark on MuJoCo.

Importing the package is cheap: heavy dependencies (mujoco, trimesh, coacd) are imported by the
submodules that need them.
"""

__version__ = "0.1.0"
