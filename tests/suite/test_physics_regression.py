"""Physics regression tests of the socialnav domain: golden trajectories, bit-identical replay, walls, people.

Golden files (`golden/<case>.json`) hold, per control step, the robot pose and the people's positions of
the open-loop cases in `regenerate_golden.py`, with the case definition and the library versions. After an
intended change of the robot, the people or the physics, regenerate them and commit them with the change:

    MUJOCO_GL=egl python tests/suite/regenerate_golden.py

Tolerances (robot and people within 2 cm, yaw within 1 degree) are far above what another CPU, BLAS or
compiler changes (1e-9 m, the cases touch no wall and no person) and below what a 5 % change of the
diffdrive robot's masses, wheel radius or servo gain, or of the people's speed, does (centimetres or
degrees, measured), let alone a changed timestep, action or walking model. They do not see the wheels'
friction (the cases never slip, and MuJoCo takes the larger of two geoms' friction: the floor's 1.0
already), nor 5 % of the planar base's gains or mass (its stiff servos track the command: 6 mm at most).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from mjsocial import suite
from mjsocial.constants import HUMAN_RADIUS, ROBOT_RADIUS
from mjsocial.robot import V_MAX

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("_mjsocial_regenerate_golden", HERE / "regenerate_golden.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

POSITION_TOL = 0.02          # m, robot and people
YAW_TOL = np.radians(1.0)    # rad
CONTACT_DISTANCE = ROBOT_RADIUS + HUMAN_RADIUS  # m, centre distance at which the robot touches a capsule


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------------------------------------------------
# 1. Golden trajectories

@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_replay_matches_golden_trajectory(name):
    path = golden.GOLDEN_DIR / f"{name}.json"
    record = json.loads(path.read_text())
    assert record["definition"] == json.loads(json.dumps(golden.CASES[name])), (
        f"{path} was recorded for another case definition; run `{golden.REGENERATE}`")
    traj = golden.run_case(golden.CASES[name])
    where = (f"{name}: recorded with mujoco {record['versions']['mujoco']}, mjsocial "
             f"{record['versions']['mjsocial']}; now mujoco {mujoco.__version__}. If the change is intended, "
             f"run `{golden.REGENERATE}`")

    assert len(traj["robot_pose"]) == record["steps"], f"episode ran {len(traj['robot_pose'])} steps; {where}"
    np.testing.assert_array_equal(traj["last"], record["last"], err_msg=f"termination step moved; {where}")
    np.testing.assert_array_equal(traj["static_contact"], record["static_contact"], err_msg=where)
    np.testing.assert_array_equal(traj["human_contact"], record["human_contact"], err_msg=where)

    want = np.array(record["robot_pose"])
    xy_err = np.linalg.norm(traj["robot_pose"][:, :2] - want[:, :2], axis=1)
    yaw_err = np.abs(_wrap(traj["robot_pose"][:, 2] - want[:, 2]))
    humans_want = np.array(record["humans"]).reshape(traj["humans"].shape)
    human_err = np.linalg.norm(traj["humans"] - humans_want, axis=-1) if humans_want.size else np.zeros(1)
    assert xy_err.max() < POSITION_TOL, f"robot off by {xy_err.max():.4f} m at step {xy_err.argmax()}; {where}"
    assert yaw_err.max() < YAW_TOL, f"yaw off by {np.degrees(yaw_err.max()):.3f} deg at step {yaw_err.argmax()}; {where}"
    assert human_err.max() < POSITION_TOL, f"people off by {human_err.max():.4f} m; {where}"


def test_golden_cases_move_the_robot_and_the_people():
    """The golden files are worth comparing against: the robot travels and turns, people walk."""
    for name in golden.CASES:
        record = json.loads((golden.GOLDEN_DIR / f"{name}.json").read_text())
        pose, humans = np.array(record["robot_pose"]), np.array(record["humans"])
        assert record["regenerate"] == golden.REGENERATE
        assert np.linalg.norm(pose[-1, :2] - pose[0, :2]) > 0.5 or abs(_wrap(pose[-1, 2] - pose[0, 2])) > 1.0, name
        assert humans.shape[1] >= 1 and np.linalg.norm(humans[-1] - humans[0], axis=-1).max() > 0.5, name
        assert not any(record["static_contact"]) and not any(record["human_contact"]), name


# ---------------------------------------------------------------------------------------------------------
# 2. Bit-identical replay

@pytest.mark.parametrize("name", ["medium_continuous"])
def test_two_fresh_envs_replay_bit_identically(name):
    case = golden.CASES[name]
    a = golden.run_case(case, with_depth=True)
    b = golden.run_case(case, with_depth=True)
    assert a["depth"].std() > 0.01  # the images show something
    for key in ("qpos", "depth", "humans", "robot_pose"):
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert a[key].tobytes() == b[key].tobytes(), f"{key} differs between two fresh envs"


def test_reset_replays_the_same_episode_bit_identically():
    """Per-episode state is recreated at reset: the second episode on one env equals the first."""
    case = golden.CASES["small_discrete"]
    env = golden.make_env(case)
    first = golden.run_case(case, env=env, with_depth=True)
    second = golden.run_case(case, env=env, with_depth=True)
    assert golden.trajectory_digest(first) == golden.trajectory_digest(second)


def test_another_process_replays_bit_identically():
    name = "medium_continuous"
    here = golden.trajectory_digest(golden.run_case(golden.CASES[name], with_depth=True))
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run([sys.executable, str(HERE / "regenerate_golden.py"), "--digest", name],
                         capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == here


# ---------------------------------------------------------------------------------------------------------
# 3. Walls: the robot never passes through one at full speed

WALL_STEPS = 40
#: m, the deepest the robot's bumper or column may sink into a hull at any MuJoCo step of the drive: stiff
#: contacts keep it to 1.4-3.0 cm at full speed; a hull it passed through would be entered by up to its 0.25 m
#: radius.
MAX_PENETRATION = 0.05


class _Penetration:
    """The deepest the robot's bumper or column sinks into any collision hull over the MuJoCo steps of a control
    step, measured by `mujoco.mj_geomDistance` on the states the step went through: whether or not MuJoCo's
    collision pass sees the pair (a hull that stopped colliding is measured all the same)."""

    def __init__(self, physics):
        self.model = model = physics.model.ptr
        self.scratch = mujoco.MjData(model)
        self.parts = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"robot/{name}")
                      for name in ("bumper", "column")]
        self.hulls = np.array([g for g in range(model.ngeom)
                               if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("hull_")])
        data = physics.data.ptr
        centre = data.geom_xpos[self.hulls] + np.einsum("nij,nj->ni", data.geom_xmat[self.hulls].reshape(-1, 3, 3),
                                                         model.geom_aabb[self.hulls, :3])
        half = np.einsum("nij,nj->ni", np.abs(data.geom_xmat[self.hulls].reshape(-1, 3, 3)),
                         model.geom_aabb[self.hulls, 3:])
        self.lo, self.hi = (centre - half)[:, :2], (centre + half)[:, :2]   # the hulls' world boxes, x and y

    def deepest(self, states) -> float:
        deepest = 0.0
        for state in states:
            mujoco.mj_setState(self.model, self.scratch, state, int(mujoco.mjtState.mjSTATE_FULLPHYSICS))
            mujoco.mj_kinematics(self.model, self.scratch)
            for part in self.parts:
                xy = self.scratch.geom_xpos[part, :2]
                near = self.hulls[np.all((self.lo - 0.3 <= xy) & (xy <= self.hi + 0.3), axis=1)]
                for hull in near:
                    distance = mujoco.mj_geomDistance(self.model, self.scratch, part, int(hull), 0.3, None)
                    deepest = max(deepest, -distance)
        return deepest


def _wall_starts(navmap, goal, count: int, rng: np.random.Generator):
    """``count`` navigable (x, y, yaw) 0.5-1.5 m from the nearest blocked cell, facing it (or 30 deg off).

    All lie over 3 m from ``goal`` (x, y m), so that the drive (at most 1.5 m) cannot end the episode with
    a success (robosense: within 1 m of the goal).
    """
    dist, (bi, bj) = ndimage.distance_transform_edt(navmap.free, return_indices=True)
    dist = dist * navmap.resolution
    far = np.linalg.norm(navmap.cell_to_world(np.argwhere(np.ones(navmap.shape, bool))) - goal, axis=1) > 3.0
    cells = np.argwhere(navmap.navigable & (dist > 0.5) & (dist < 1.5) & far.reshape(navmap.shape))
    picks = cells[rng.choice(len(cells), size=count, replace=False)]
    starts = []
    for k, (i, j) in enumerate(picks):
        xy = navmap.cell_to_world([i, j])
        wall = navmap.cell_to_world([bi[i, j], bj[i, j]])
        yaw = np.arctan2(*(wall - xy)[::-1]) + (np.radians(30) if k % 2 else 0.0)
        starts.append((xy, yaw))
    return starts


@pytest.mark.parametrize("action", ["discrete", "continuous"])
@pytest.mark.parametrize("episode", ["val-000-small_0000", "val-001-medium_0000", "val-002-large_0000"])
def test_full_speed_into_a_wall_never_crosses_it(episode, action):
    area = episode.split("-")[2].split("_")[0]
    env = suite.load("socialnav", area if action == "discrete" else f"{area}_continuous",
                     task_kwargs={"seed": 0, "episode_ids": [episode], "humans": False, "observation": "state"})
    env.reset()
    navmap = env.physics.scene.asset.navmap
    free_labels, _ = ndimage.label(navmap.free)
    forward = 1 if action == "discrete" else np.array([V_MAX, 0.0])
    rng = np.random.default_rng(sum(map(ord, episode + action)))
    penetration = _Penetration(env.physics)
    for xy, yaw in _wall_starts(navmap, env.task.goal, 8, rng):
        env.reset()
        env.physics.scene.robot.set_pose(env.physics.data.ptr, xy[0], xy[1], yaw,
                                         env.physics.scene.asset.floor_height)
        mujoco.mj_forward(env.physics.model.ptr, env.physics.data.ptr)
        start_label = free_labels[tuple(navmap.world_to_cell(xy))]
        centres, contact, deepest = [xy], [], 0.0
        for _ in range(WALL_STEPS):
            assert not env.step(forward).last()
            centres.append(env.physics.robot_pose()[:2].copy())
            contact.append(env.physics.static_contact)
            deepest = max(deepest, penetration.deepest(env.physics.substep_states))
        centres = np.array(centres)
        # The centre's path, sampled every ~1 cm, stays on free floor of the start's component.
        seg = np.linspace(0, 1, 26)[:, None, None]
        path = (centres[:-1] + seg * (centres[1:] - centres[:-1])).reshape(-1, 2)
        ij = navmap.world_to_cell(path)
        labels = free_labels[ij[:, 0], ij[:, 1]]
        where = f"{area}/{action} from {np.round(xy, 2)} yaw {np.degrees(yaw):.0f} deg"
        assert (labels == start_label).all(), f"{where}: the centre left its free region at {path[labels != start_label][0]}"
        assert any(contact), f"{where}: drove {WALL_STEPS} steps toward a wall without static contact"
        assert deepest < MAX_PENETRATION, f"{where}: the robot sank {deepest:.3f} m into a hull"
        # It is held by the wall: the last 10 steps (2.5 m at full speed) move it less than 0.5 m in all; a
        # robot that meets the wall at 30 deg may still slide along it.
        assert np.linalg.norm(centres[-1] - centres[-11]) < 0.5, f"{where}: still moving fast after the wall"


# ---------------------------------------------------------------------------------------------------------
# 4. People: contact is detected exactly when the capsule reaches the robot, and ends the episode

COLLISION_EPISODE = "val-001-medium_0001"


def _collision_env():
    return suite.load("socialnav", "medium", task_kwargs={
        "seed": 0, "episode_ids": [COLLISION_EPISODE], "robot_visible": False, "protocol": "robosense",
        "observation": "state"})


OFFSETS = (0.0, 0.4, 0.8)  # m, the robot's distance from the person's path: overlaps, grazes, misses


@pytest.fixture(scope="module")
def crossing():
    """Where person 0 walks past: (path point, unit normal) with the robot fitting at every offset.

    People ignore an invisible robot, so their walk is the same wherever it stands.
    """
    env = _collision_env()
    env.reset()
    navmap = env.physics.scene.asset.navmap
    env.physics.scene.robot.set_pose(env.physics.data.ptr, 0.0, 0.0, 0.0,
                                     env.physics.scene.asset.floor_height)  # out of everyone's way
    walk = []
    for _ in range(40):
        assert not env.step(0).last()
        walk.append(env.task.crowd.positions[0].copy())
    walk = np.array(walk)
    for k in range(4, len(walk) - 1):
        step = walk[k + 1] - walk[k - 1]
        if np.linalg.norm(step) < 0.3:  # not walking steadily
            continue
        heading = step / np.linalg.norm(step)
        for normal in (np.array([-heading[1], heading[0]]), np.array([heading[1], -heading[0]])):
            spots = walk[k] + np.multiply.outer(OFFSETS, normal)
            if navmap.is_navigable(spots).all():
                return walk[k], normal
    raise AssertionError(f"{COLLISION_EPISODE}: person 0 never walks where the robot fits beside the path")


@pytest.mark.parametrize("offset, touches", [(OFFSETS[0], True), (OFFSETS[1], True), (OFFSETS[2], False)])
def test_human_contact_flag_is_exact_and_ends_the_episode(crossing, offset, touches):
    point, normal = crossing
    spot = point + offset * normal
    env = _collision_env()
    env.reset()
    physics = env.physics
    assert physics.scene.asset.navmap.is_navigable(spot)
    physics.scene.robot.set_pose(physics.data.ptr, spot[0], spot[1], 0.0, physics.scene.asset.floor_height)
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    assert np.linalg.norm(env.task.crowd.positions - spot, axis=1).min() > CONTACT_DISTANCE + 0.2

    # Per physics step: the closest person-robot centre distance the collision pass sees (positions before
    # the step's integration: the robot where the previous step left it, the people at this step's
    # mocap poses), and the verdict of the robot-person contact sensors.
    scene, n = physics.scene, env.task.crowd.count
    qpos_x = 1 + scene.robot.qpos_adr[0]  # the base joint; mjSTATE_FULLPHYSICS is (time, qpos, ...)

    def substeps():
        states = physics.substep_states
        before = np.vstack([robot_xy, states[:-1, qpos_x:qpos_x + 2]])
        people, _ = env.task.crowd.poses_at_substeps(len(states))
        d = np.linalg.norm(people - before[:, None, :], axis=2).min(axis=1)
        return d, physics.substep_sensordata[:, scene.human_contact_sensors[:n]].any(axis=1)

    contact_step = None
    for step in range(30):
        robot_xy = physics.robot_pose()[:2]
        ts = env.step(0)  # STOP: under robosense, STOP does not end the episode
        d, flag = substeps()
        assert not flag[d > CONTACT_DISTANCE + 0.005].any(), f"contact reported at {d[flag].min():.4f} m"
        assert flag[d < CONTACT_DISTANCE - 0.005].all(), f"contact missed at {d[~flag].min():.4f} m"
        assert physics.human_contact == flag.any()
        if physics.human_contact:
            contact_step = step
            assert ts.last() and ts.discount == 0.0
            assert env.task.episode_metrics["human_collision"] == 1.0
            assert env.task.episode_metrics["episode_length"] == step + 1
            break
        assert not ts.last()
    assert (contact_step is not None) == touches, f"offset {offset} m: contact at step {contact_step}"


def test_human_contact_made_in_a_steps_final_state_is_reported_on_that_step():
    """The robot driving at 1 m/s into a person standing still, from 50 start offsets 5 mm apart: the contact is
    reported on the first control step whose states touch the person, also where only the final state does
    (the substeps' sensors see each state before its integration; without the final-state check 4 of the 50
    were reported a step late). The test above keeps the robot still, where that check never matters."""
    env = _collision_env()
    env.reset()
    physics, task = env.physics, env.task
    model, data, scene, n = physics.model.ptr, physics.data.ptr, physics.scene, task.substeps(physics)
    navmap = scene.asset.navmap
    clearance = ndimage.distance_transform_edt(navmap.free) * navmap.resolution
    x0, y0 = navmap.cell_to_world(np.unravel_index(np.argmax(clearance), clearance.shape))
    assert clearance.max() > 1.0, "no open spot for the robot and the person"
    people = task.crowd.count
    standing = np.tile([x0 + 0.9, y0 + 50.0], (n, people, 1))   # everyone parked far off but person 0
    standing[:, 0] = (x0 + 0.9, y0)
    controls = scene.robot.controls(np.tile([1.0, 0.0], (n, 1)))
    probe, full = mujoco.MjData(model), int(mujoco.mjtState.mjSTATE_FULLPHYSICS)

    def touches(state):
        mujoco.mj_setState(model, probe, state, full)
        probe.mocap_pos[:], probe.mocap_quat[:] = data.mocap_pos, data.mocap_quat
        mujoco.mj_forward(model, probe)
        return bool(probe.sensordata[scene.human_contact_sensors].any())

    late = []
    for start in np.arange(0.0, 0.25, 0.005):
        env.reset()
        scene.robot.set_pose(data, x0 + start - 0.3, y0, 0.0, scene.asset.floor_height)
        mujoco.mj_forward(model, data)
        data.qvel[scene.robot.dof_adr[0]] = 1.0                 # already at full speed, wheels rolling
        for j in (1, 2):
            data.qvel[scene.robot.dof_adr[j]] = 1.0 / scene.robot.wheel_radius
        touched = reported = None
        for k in range(6):
            physics.queue_robot_controls(controls)
            physics.queue_human_motion(standing, np.zeros((n, people)))
            physics.step(n)
            if touched is None and any(touches(state) for state in physics.substep_states):
                touched = k
            if reported is None and physics.human_contact:
                reported = k
            if touched is not None and reported is not None:
                break
        assert touched is not None, f"start {start:.3f} m: the robot never reached the person"
        if reported != touched:
            late.append((round(float(start), 3), touched, reported))
    assert not late, f"(start m, step touching, step reported): {late}"


# ---------------------------------------------------------------------------------------------------------
# 5. One control step in one rollout call is MuJoCo stepped by hand

def test_rollout_step_equals_stepping_mujoco_by_hand():
    """`Physics.step` (mujoco.rollout, contact sensors) against the plain loop it replaces: set the queued
    controls and mocap poses, mj_step, scan data.contact. Same state bit for bit, same contact flags.

    Each mj_step's contacts are those of the state before its integration. So the flags cover, besides,
    the final state (collided on a copy), and the hull contacts of the first state only where no step has
    counted them: at an episode's start."""
    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0, "observation": "state"})
    env.reset()
    physics, task = env.physics, env.task
    scene = physics.scene
    model, data = physics.model.ptr, physics.data.ptr
    by_hand, final = mujoco.MjData(model), mujoco.MjData(model)
    robot_geoms = set(np.flatnonzero(model.body_rootid[model.geom_bodyid] == scene.robot.body_id))
    human_geoms, hull_geoms = set(scene.humans.geom_ids), {i for i in range(model.ngeom)
                                                            if model.geom(i).name.startswith("hull_")}
    rng = np.random.default_rng(0)
    contacts_seen = set()
    episode_start = True

    def touching(d):
        pairs = [{int(g1), int(g2)} for g1, g2 in d.contact.geom[:d.ncon]]
        return (any(p & robot_geoms and p & human_geoms for p in pairs),
                any(p & robot_geoms and p & hull_geoms for p in pairs))

    for step in range(60):
        mujoco.mj_copyData(by_hand, model, data)
        action = int(rng.integers(1, 4))
        task.before_step(action, physics)
        controls, (positions, yaws) = physics._robot_controls, physics._human_poses
        n = yaws.shape[1]
        human, static = False, False
        for k in range(task.substeps(physics)):
            by_hand.ctrl[list(scene.robot.actuator_ids)] = controls[k]
            by_hand.mocap_pos[scene.humans.mocap_ids[:n], :2] = positions[k]
            by_hand.mocap_pos[scene.humans.mocap_ids[:n], 2] = scene.asset.floor_height
            by_hand.mocap_quat[scene.humans.mocap_ids[:n]] = np.stack(
                [np.cos(yaws[k] / 2), np.zeros(n), np.zeros(n), np.sin(yaws[k] / 2)], axis=1)
            mujoco.mj_step(model, by_hand)
            human_k, static_k = touching(by_hand)
            human |= human_k
            static |= static_k and (k > 0 or episode_start)
        mujoco.mj_copyData(final, model, by_hand)
        mujoco.mj_kinematics(model, final)
        mujoco.mj_collision(model, final)
        human_k, static_k = touching(final)
        human, static = human or human_k, static or static_k
        physics.step(task.substeps(physics))
        for name in ("qpos", "qvel", "qacc_warmstart", "mocap_pos", "mocap_quat", "time"):
            assert np.array_equal(getattr(data, name), getattr(by_hand, name)), f"step {step}: {name} differs"
        assert (physics.human_contact, physics.static_contact) == (human, static), f"step {step}"
        contacts_seen |= {("human", human), ("static", static)}
        task.after_step(physics)
        episode_start = bool(task.terminal)
        if task.terminal:
            env.reset()
    assert ("static", True) in contacts_seen  # a random walk bumps into the furniture
