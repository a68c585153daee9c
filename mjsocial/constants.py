"""The task's physical numbers, defined once (see DESIGN.md, "The task, with the numbers").

Units: metres, seconds, radians. Frame: MuJoCo world, Z up.
"""

ROBOT_RADIUS = 0.25          # m, chassis radius; the navigability map is inflated by this
ROBOT_HEIGHT = 1.30          # m, top of the robot's column used for occupancy
CAMERA_HEIGHT = 1.25         # m above the floor
CAMERA_HFOV_DEG = 90.0       # horizontal field of view of the depth camera
LIDAR_HEIGHT = 0.30          # m above the floor: the state mode's planar lidar, at the chassis centre
STEP_HEIGHT = 0.10           # m, geometry below floor + this does not block the robot

HUMAN_RADIUS = 0.30          # m, capsule radius
HUMAN_HEIGHT = 1.70          # m, capsule total height

DEPTH_MAX = 10.0             # m, depth is clipped to [0, DEPTH_MAX] and normalised to [0, 1]
MAX_EPISODE_STEPS = 500      # control steps

FORWARD_STEP = 0.25          # m, discrete FORWARD
TURN_ANGLE_DEG = 10.0        # discrete TURN_LEFT / TURN_RIGHT

# Humans per scene area class (seed paper, fig. 3): class -> (min, max) inclusive.
AREA_CLASSES = ("small", "medium", "large")
AREA_CLASS_BOUNDS = {"small": (0.0, 40.0), "medium": (40.0, 80.0), "large": (80.0, float("inf"))}  # m²
HUMANS_PER_AREA_CLASS = {"small": (0, 2), "medium": (4, 4), "large": (6, 6)}


def area_class(area_m2: float) -> str:
    """The area class of a scene with ``area_m2`` square metres of floor."""
    for name in AREA_CLASSES:
        lo, hi = AREA_CLASS_BOUNDS[name]
        if lo <= area_m2 < hi:
            return name
    raise ValueError(f"floor area must be a non-negative number of m², got {area_m2!r}")

CONTROL_DT = 0.25            # s, one control step (FORWARD 0.25 m => robot speed 1 m/s)
PHYSICS_DT = CONTROL_DT / 15  # s (1/60), MuJoCo timestep (implicitfast): 15 physics steps per control step

# Geom groups (MuJoCo hides groups 3-5 in the default MjvOption).
GROUP_SCENE_VISUAL = 0       # the scene's visual mesh and the floor
GROUP_HUMANS = 1             # human capsules
GROUP_ROBOT = 2              # robot visuals; hidden from the robot's own depth camera
GROUP_COLLISION = 3          # CoACD hulls: collide, never rendered

# Collision bits (contype / conaffinity); the full table is in mjsocial.robot.model.
COLLISION_BIT_SCENE = 1      # floor and scene hulls: contype = conaffinity = 1
COLLISION_BIT_HUMAN = 2      # human capsules: contype = 2, conaffinity = 0 (they touch only the robot)
