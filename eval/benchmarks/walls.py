"""Wall benchmark: how often the robot cannot turn after pushing into a wall, and how far it tilts.

    python -m eval.benchmarks.walls [--split val] [--trials 150] [--seed 0] [--out DIR]

Not a timing: a measure of the robot's contact physics, for whoever changes the robot (its collision
geometry, friction, motors). In every scene of the split, ``--trials`` times: the robot is put at rest on a
random navigable cell facing a random heading (the people parked under the floor), drives 12 MOVE_FORWARD
steps (3 m: in these apartments it almost always reaches a wall or furniture and pushes on), then 10
TURN_LEFT or TURN_RIGHT steps (which of the two drawn per trial), driven as the task drives them
(`twist_ramp`, 15 MuJoCo steps per control step). Figures, per scene and in all:

- ``pushed``: trials in which the robot touched the collision hulls (walls, furniture) while driving;
- ``stuck``: pushed trials whose 10 turns turned the robot by less than 60 % of the 100° asked for;
- ``trapped``: stuck trials in which the other TURN too, driven instead from the same state (the robot
  pressed where the MOVE_FORWARDs left it), turns less than that (no discrete action backs the robot off;
  most of these turn about 1° one way and 40-57° the other, and some get free with more TURNs);
- ``turned_deg``: quantiles of the turn achieved in pushed trials;
- ``tilted_over_10_deg``, ``tilted_over_20_deg``, ``max_tilt_deg``: the largest tilt of the robot's body
  (its z axis from the vertical) during each trial.

Same seed, same figures. Prints JSON on stdout (and writes it to DIR/walls.json with --out), a short table on stderr.
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np

from eval.benchmarks import emit
from mjsocial.cli import integer, output_dir

FORWARD_STEPS = 12
TURN_STEPS = 10
STUCK_FRACTION = 0.6   # a pushed trial is stuck if it turned less than this share of the turn asked for
_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)   # all a MuJoCo step depends on (controls, warm start)


def _scene_models(split: str) -> dict:
    """{scene id: `SceneModel`} of the shipped split's scenes (state mode: no visual mesh)."""
    from mjsocial import suite

    env = suite.load("socialnav", "all_state", task_kwargs={"split": split, "seed": 0, "humans": False})
    scene_ids = sorted({episode.scene_id for episode in env.task.source.episodes})
    return {scene_id: env.task.scene_model(scene_id) for scene_id in scene_ids}


def _drive(scene, data, previous: tuple, action: int, steps: int, on_step) -> tuple:
    """Hold discrete ``action`` for ``steps`` control steps, as the task ramps it; returns the last twist."""
    from mjsocial.constants import CONTROL_DT
    from mjsocial.robot import DISCRETE_TWISTS, twist_ramp

    model, robot = scene.model, scene.robot
    substeps, actuators = int(round(CONTROL_DT / model.opt.timestep)), list(robot.actuator_ids)
    target = tuple(DISCRETE_TWISTS[action])
    for _ in range(steps):
        controls = robot.controls(twist_ramp(previous, target, substeps, model.opt.timestep, robot.wheel_track))
        for k in range(substeps):
            data.ctrl[actuators] = controls[k]
            mujoco.mj_step(model, data)
            on_step()
        previous = target
    return previous


def trial(scene, data, x: float, y: float, yaw: float, turn: int) -> dict:
    """One trial from rest at ``(x, y, yaw)`` (world, m, rad): MOVE_FORWARDs, then ``turn`` (a TURN action);
    and the other TURN instead, from the same state."""
    from mjsocial.frames import wrap_angle
    from mjsocial.robot import DiscreteAction
    from mjsocial.suite.socialnav import SETTLE_STEPS

    model, robot = scene.model, scene.robot
    mujoco.mj_resetData(model, data)
    scene.humans.set_poses(data, np.zeros((0, 2)), np.zeros(0), scene.asset.floor_height)   # all parked
    robot.set_pose(data, x, y, yaw, scene.asset.floor_height)
    mujoco.mj_forward(model, data)
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(model, data)
    state = {"tilt": 0.0, "pushed": False}

    def on_step():
        state["tilt"] = max(state["tilt"], math.degrees(robot.tilt(data)))
        state["pushed"] |= bool(data.sensordata[scene.static_contact_sensor] > 0)

    def turned_deg(previous: tuple, action: int, on_step) -> float:
        yaw_before = robot.pose(data)[2]
        _drive(scene, data, previous, action, TURN_STEPS, on_step)
        return math.degrees(abs(wrap_angle(robot.pose(data)[2] - yaw_before)))

    forward = _drive(scene, data, (0.0, 0.0), int(DiscreteAction.MOVE_FORWARD), FORWARD_STEPS, on_step)
    pressed = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, pressed, _STATE)
    result = {"turned_deg": turned_deg(forward, turn, on_step), "max_tilt_deg": state["tilt"],
              "pushed": state["pushed"]}
    # the other TURN from where the MOVE_FORWARDs left the robot (its tilt and contacts not counted)
    mujoco.mj_setState(model, data, pressed, _STATE)
    mujoco.mj_forward(model, data)
    other = DiscreteAction.TURN_LEFT + DiscreteAction.TURN_RIGHT - turn
    result["other_turned_deg"] = turned_deg(forward, int(other), lambda: None)
    return result


def _summary(trials: list[dict]) -> dict:
    from mjsocial.constants import CONTROL_DT
    from mjsocial.robot import TURN_RATE

    asked = math.degrees(TURN_RATE * CONTROL_DT) * TURN_STEPS
    pushed = [t for t in trials if t["pushed"]]
    turned = np.array([t["turned_deg"] for t in pushed])
    either = np.array([max(t["turned_deg"], t["other_turned_deg"]) for t in pushed])
    tilts = np.array([t["max_tilt_deg"] for t in trials])
    return {"trials": len(trials), "pushed": len(pushed),
            "stuck": int((turned < STUCK_FRACTION * asked).sum()),
            "trapped": int((either < STUCK_FRACTION * asked).sum()), "turn_asked_deg": asked,
            "turned_deg": {q: float(np.percentile(turned, p)) if len(turned) else None
                           for q, p in (("p10", 10), ("p50", 50), ("p90", 90))},
            "tilted_over_10_deg": int((tilts > 10).sum()), "tilted_over_20_deg": int((tilts > 20).sum()),
            "max_tilt_deg": float(tilts.max()) if len(tilts) else None}


def run(split: str, trials: int, seed: int) -> dict:
    from mjsocial.robot import DiscreteAction

    results, everything = {}, []
    for index, (scene_id, scene) in enumerate(_scene_models(split).items()):
        rng = np.random.default_rng([seed, index])
        data = mujoco.MjData(scene.model)
        cells = np.argwhere(scene.asset.navmap.navigable)
        done = []
        for _ in range(trials):
            x, y = scene.asset.navmap.cell_to_world(cells[rng.integers(len(cells))])
            yaw = rng.uniform(-math.pi, math.pi)
            turn = int(rng.choice([DiscreteAction.TURN_LEFT, DiscreteAction.TURN_RIGHT]))
            done.append(trial(scene, data, float(x), float(y), float(yaw), turn))
        results[scene_id] = _summary(done)
        everything += done
    return {"split": split, "seed": seed, "trials_per_scene": trials, "scenes": results,
            "all": _summary(everything)}


def table(results: dict) -> str:
    lines = [f"walls, split {results['split']}, {results['trials_per_scene']} trials per scene ({FORWARD_STEPS} "
             f"MOVE_FORWARD, then {TURN_STEPS} TURNs asking {results['all']['turn_asked_deg']:.0f}°):"]
    for name, s in (*results["scenes"].items(), ("all", results["all"])):
        lines.append(f"  {name}: {s['stuck']} of {s['pushed']} pushed could not turn (< 60 %), {s['trapped']} "
                     f"either way; tilted > 10°: "
                     f"{s['tilted_over_10_deg']}, > 20°: {s['tilted_over_20_deg']}, max {s['max_tilt_deg']:.1f}°")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--split", default="val", help="a split of the shipped splits (assets/splits)")
    p.add_argument("--trials", type=integer(1), default=150, help="trials per scene")
    p.add_argument("--seed", type=integer(0), default=0)
    p.add_argument("--out", type=output_dir, default=None)
    args = p.parse_args(argv)
    results = run(args.split, args.trials, args.seed)
    emit(results, table(results), args.out, "walls.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
