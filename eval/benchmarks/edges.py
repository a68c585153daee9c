"""Edge benchmark: the robot driven at full speed into the edge of a table top, at many top heights.

    python -m eval.benchmarks.edges [--out DIR]

Not a timing: a measure of the robot's contact physics, for whoever changes the robot, beside
`eval.benchmarks.walls`. Pushing an edge higher than about 0.43 m at full thrust tips the robot back onto
its rear supports; on some edges it then yaws to and fro while its wheels push on. In a flat world (a box
floor and a table top 4 cm thick, without legs, whose near edge is 2 m ahead of the robot), the robot starts
at rest, square to the edge or ``OBLIQUE_DEG`` off, and is driven at full speed (``V_MAX``, the wheel
commands set at once) for ``SECONDS``. Per case (top height, approach):

- ``yaw_swing_deg``: peak-to-peak yaw over the last ``HELD_SECONDS`` (the robot held at the edge: a few
  degrees; turning or swinging to and fro: tens);
- ``max_tilt_deg``: the largest tilt of its body (its z axis from the vertical) over the same time;
- ``front_m``: where its front (centre + ``ROBOT_RADIUS`` along x) ends; the edge is at ``EDGE_X``.

The summary counts the cases whose swing exceeds ``SWING_LIMIT_DEG``. Deterministic: no random draws.
Prints JSON on stdout (and writes it to DIR/edges.json with --out), a short table on stderr.
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np

from eval.benchmarks import emit
from mjsocial.cli import output_dir

EDGE_X = 2.0               # m, the table top's near edge, ahead of the robot's start at the origin (+x)
HEIGHTS = tuple(round(0.30 + 0.05 * k, 2) for k in range(19))   # m, table tops 0.30-1.20
OBLIQUE_DEG = 17.0         # the oblique approach, degrees off square
SECONDS = 12.0             # s driven
HELD_SECONDS = 8.0         # s at the end over which the swing and the tilt are taken
SWING_LIMIT_DEG = 10.0     # a case swings if its yaw ranges over more than this


def _world(height: float):
    """(model, data, Robot): the robot at rest at the origin, a table top ``height`` m up beyond EDGE_X."""
    from mjsocial.robot import COLLISION_BIT_SCENE, Robot, add_robot

    spec = mujoco.MjSpec()
    scene = dict(type=mujoco.mjtGeom.mjGEOM_BOX, contype=COLLISION_BIT_SCENE, conaffinity=COLLISION_BIT_SCENE)
    spec.worldbody.add_geom(name="floor", size=[30, 30, 0.05], pos=[0, 0, -0.05], **scene)
    spec.worldbody.add_geom(name="table", size=[0.5, 3, 0.02], pos=[EDGE_X + 0.5, 0, height - 0.02], **scene)
    add_robot(spec)
    model = spec.compile()
    return model, mujoco.MjData(model), Robot.from_model(model)


def case(height: float, yaw_deg: float) -> dict:
    """One drive at a table top ``height`` m up, starting ``yaw_deg`` off square (see the module docstring)."""
    from mjsocial.constants import ROBOT_RADIUS
    from mjsocial.robot import V_MAX
    from mjsocial.suite.socialnav import SETTLE_STEPS

    model, data, robot = _world(height)
    robot.set_pose(data, 0.0, 0.0, math.radians(yaw_deg))
    mujoco.mj_forward(model, data)
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(model, data)
    robot.set_twist(data, V_MAX, 0.0)
    steps, held = round(SECONDS / model.opt.timestep), round(HELD_SECONDS / model.opt.timestep)
    yaws, tilts = [], []
    for k in range(steps):
        mujoco.mj_step(model, data)
        if k >= steps - held:
            yaws.append(robot.pose(data)[2])
            tilts.append(robot.tilt(data))
    return {"height_m": height, "yaw_deg": yaw_deg, "yaw_swing_deg": math.degrees(float(np.ptp(np.unwrap(yaws)))),
            "max_tilt_deg": math.degrees(max(tilts)), "front_m": float(robot.pose(data)[0] + ROBOT_RADIUS)}


def run(heights=HEIGHTS) -> dict:
    cases = [case(h, yaw) for h in heights for yaw in (0.0, OBLIQUE_DEG)]
    swinging = [c for c in cases if c["yaw_swing_deg"] > SWING_LIMIT_DEG]
    return {"edge_x_m": EDGE_X, "seconds": SECONDS, "held_seconds": HELD_SECONDS, "cases": cases,
            "swinging": len(swinging), "swinging_heights_m": sorted({c["height_m"] for c in swinging}),
            "max_swing_deg": max(c["yaw_swing_deg"] for c in cases),
            "max_tilt_deg": max(c["max_tilt_deg"] for c in cases)}


def table(results: dict) -> str:
    lines = [f"edges: full speed into a table top's edge, square and {OBLIQUE_DEG:.0f}° off; yaw swing and tilt "
             f"over the last {results['held_seconds']:.0f} s:"]
    for c in results["cases"]:
        lines.append(f"  top {c['height_m']:.2f} m, {c['yaw_deg']:4.1f}° off: swing {c['yaw_swing_deg']:5.1f}°, "
                     f"tilt {c['max_tilt_deg']:4.1f}°, front at {c['front_m']:.3f} m")
    lines.append(f"  {results['swinging']} of {len(results['cases'])} cases swing more than {SWING_LIMIT_DEG:.0f}° "
                 f"(at most {results['max_swing_deg']:.1f}°); tilt at most {results['max_tilt_deg']:.1f}°")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=output_dir, default=None)
    args = p.parse_args(argv)
    results = run()
    emit(results, table(results), args.out, "edges.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
