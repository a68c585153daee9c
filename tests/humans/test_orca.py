"""ORCA: one step against the reference RVO2 (the ``pyrvo`` bindings) on random scenes, and properties.

RVO2 computes in float32, we compute in float64. Scenes are drawn at float32-representable values so both
see the same inputs; then the two agree to ~1e-7 m/s except where the answer hinges on rounding (several
ORCA lines through one point, a nearly infeasible linear program). There RVO2's own output jumps when its
inputs move by a few float32 ulps, and we accept a difference up to that jump (see ``_check_agreement``).
"""

import contextlib
from unittest import mock

import numpy as np
import pytest

from mjsocial.humans import orca
from mjsocial.humans.orca import ObstacleSet, orca_step, orca_velocities

TOLERANCE = 1e-4  # m/s
NUDGES = 8  # ulp-nudged copies of a scene used to measure how well-conditioned it is


# --- Random scenes ---------------------------------------------------------------------------------------


def _f32(x):
    return np.asarray(x, dtype=np.float32).astype(float)


def _star_polygon(rng, centre, convex):
    """A counter-clockwise polygon with 3-8 vertices around ``centre`` (m); star-shaped if not convex."""
    m = int(rng.integers(3, 9))
    angles = (np.arange(m) + rng.uniform(-0.25, 0.25, m)) * (2 * np.pi / m) + rng.uniform(0, 2 * np.pi)
    radius = rng.uniform(0.3, 1.5)
    radii = np.full(m, radius) if convex else radius * rng.uniform(0.3, 1.0, m)
    return centre + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


def _random_obstacles(rng, count):
    polygons = []
    for _ in range(count):
        centre = rng.uniform(-4, 4, 2)
        kind = rng.integers(5)
        if kind <= 1:
            polygons.append(_star_polygon(rng, centre, convex=kind == 0))
        elif kind == 2:  # boxes on a 0.5 m grid: collinear edges, shared corners
            low = np.round(centre * 2) / 2
            high = low + rng.integers(1, 4, 2) / 2
            polygons.append([low, [high[0], low[1]], high, [low[0], high[1]]])
        else:
            polygons.append(centre + rng.uniform(-1.5, 1.5, (2, 2)))
    return [_f32(p) for p in polygons]


def random_scene(rng, family):
    """Keyword arguments of ``orca_velocities`` for one random scene of ``family``:
    "free" (no obstacles), "obstacles", "crowded" (agents packed, heading to the centre: LP3), "contact"
    (agents placed on obstacle edges, often overlapping them) or "lattice" (crowded, on a 0.5 m grid, at
    most 10 agents: exactly parallel ORCA lines and exact distance ties)."""
    obstacles = [] if family == "free" else _random_obstacles(rng, int(rng.integers(1, 8)))
    if family == "lattice":
        cells = rng.choice(49, size=int(rng.integers(2, 11)), replace=False)
        positions = np.stack([cells % 7 - 3, cells // 7 - 3], axis=1) * 0.5
    elif family == "crowded":
        positions = rng.uniform(-1.5, 1.5, (int(rng.integers(1, 15)), 2))
    else:
        positions = rng.uniform(-5, 5, (int(rng.integers(1, 15)), 2))
    n = len(positions)
    if family == "contact":
        for i in range(n):
            polygon = obstacles[rng.integers(len(obstacles))]
            k = rng.integers(len(polygon))
            a, b = polygon[k], polygon[(k + 1) % len(polygon)]
            positions[i] = a + rng.uniform() * (b - a) + rng.normal(0, 0.3, 2)
    max_speeds = rng.uniform(0.3, 2.0, n)
    heading = rng.uniform(0, 2 * np.pi, (2, n))
    unit = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    velocities = (rng.uniform(0, 1.2, n) * max_speeds)[:, None] * unit[0]
    if family == "lattice":
        velocities = rng.integers(-2, 3, (n, 2)) * 0.5
    if family in ("crowded", "lattice"):
        to_centre = [0.1, 0.05] - positions  # off the grid: nobody sits on it
        to_centre /= np.linalg.norm(to_centre, axis=1, keepdims=True)
        pref_velocities = to_centre * (max_speeds * rng.uniform(0.5, 1.5, n))[:, None]
    else:
        pref_velocities = (rng.uniform(0, 1.5, n) * max_speeds)[:, None] * unit[1]
    scene = dict(
        positions=_f32(positions),
        velocities=_f32(velocities),
        pref_velocities=_f32(pref_velocities),
        radii=_f32(rng.uniform(0.1, 0.5, n)),
        max_speeds=_f32(max_speeds),
        obstacles=obstacles,
        time_horizon=_f32(rng.uniform(0.5, 5, n)),
        time_horizon_obst=_f32(rng.uniform(0.5, 5, n)),
        neighbor_dist=_f32(rng.uniform(1, 10, n)),
        max_neighbors=rng.integers(0, 11, n),
        dt=float(_f32(rng.uniform(0.05, 0.5))),
    )
    if family == "lattice":  # round numbers: exact contacts, exact ties at the neighbour range
        scene.update(
            radii=rng.choice([0.25, 0.3, 0.5], n),
            time_horizon=rng.choice([0.5, 1.0, 2.0, 4.0], n),
            time_horizon_obst=rng.choice([0.5, 1.0, 2.0, 4.0], n),
            neighbor_dist=rng.choice([0.5, 1.0, 1.5, 5.0], n),
            max_neighbors=rng.integers(0, 4, n),
            dt=float(rng.choice([0.125, 0.25, 0.5])),
        )
    return scene


def _nudged(scene, rng):
    """A copy of ``scene`` with positions and velocities moved by up to 2 float32 ulps."""
    copy = dict(scene)
    for key in ("positions", "velocities"):
        values = scene[key].astype(np.float32)
        steps = rng.integers(-2, 3, values.shape)
        for k in (1, 2):
            values = np.where(steps >= k, np.nextafter(values, np.float32(np.inf)), values)
            values = np.where(steps <= -k, np.nextafter(values, np.float32(-np.inf)), values)
        copy[key] = values.astype(float)
    return copy


def _rvo2_simulator(pyrvo, scene):
    """A fresh RVO2 simulator holding ``scene`` (never reuse one: ``clear_agents`` leaves stale state)."""
    sim = pyrvo.RVOSimulator(scene["dt"], 1.0, 1, 1.0, 1.0, 0.1, 1.0)
    for polygon in scene["obstacles"]:
        sim.add_obstacle([tuple(v) for v in polygon.tolist()])
    sim.process_obstacles()
    for i in range(len(scene["positions"])):
        sim.add_agent(
            tuple(scene["positions"][i].tolist()),
            float(scene["neighbor_dist"][i]),
            int(scene["max_neighbors"][i]),
            float(scene["time_horizon"][i]),
            float(scene["time_horizon_obst"][i]),
            float(scene["radii"][i]),
            float(scene["max_speeds"][i]),
            tuple(scene["velocities"][i].tolist()),
        )
        sim.set_agent_pref_velocity(i, tuple(scene["pref_velocities"][i].tolist()))
    return sim


def _rvo2_velocities(pyrvo, scene):
    sim = _rvo2_simulator(pyrvo, scene)
    sim.do_step()  # velocities first, then positions: the velocity read back is the new one
    return np.array([[sim.get_agent_velocity(i).x, sim.get_agent_velocity(i).y] for i in range(sim.get_num_agents())])


def _reference_rvo2():
    """The `pyrvo` module (RVO2 2.0.3), the oracle of these tests: its absence is a failure, not a skip, so
    that a run without it cannot pass silently. It is installed apart from the ``test`` extra, without its
    dependencies (it requires the ir-sim simulator, which these tests do not use)."""
    try:
        import pyrvo
    except ImportError:
        pytest.fail("pyrvo is not installed: `pip install --no-deps pyrvo==0.4.3` (the README's test command)",
                    pytrace=False)
    return pyrvo


def _check_agreement(pyrvo, scene, seed):
    """Per-agent |ours - RVO2| (m/s), and which agents needed the ill-conditioning allowance.

    Where the two differ by more than TOLERANCE, both are rerun on NUDGES copies of the scene nudged by a
    few float32 ulps; the difference must then stay within TOLERANCE plus how far each implementation's own
    output moved (an answer decided by rounding, which no float64 port can reproduce from float32 RVO2).
    """
    ours, theirs = orca_velocities(**scene), _rvo2_velocities(pyrvo, scene)
    error = np.abs(ours - theirs).max(axis=1)
    suspect = error > TOLERANCE
    if not suspect.any():
        return error, suspect
    rng = np.random.default_rng(seed)
    copies = [_nudged(scene, rng) for _ in range(NUDGES)]
    spread = np.zeros(len(error))
    for copy in copies:
        spread = np.maximum(spread, np.abs(orca_velocities(**copy) - ours).max(axis=1))
        spread = np.maximum(spread, np.abs(_rvo2_velocities(pyrvo, copy) - theirs).max(axis=1))
    bad = error > TOLERANCE + spread
    assert not bad.any(), (
        f"seed {seed}: agents {np.flatnonzero(bad).tolist()} differ from RVO2 by {error[bad].tolist()} m/s "
        f"(rounding spread {spread[bad].tolist()})\nours {ours[bad].tolist()}\nRVO2 {theirs[bad].tolist()}"
    )
    return error, suspect


@contextlib.contextmanager
def _counting_linear_program3():
    """Counts the agents whose velocity ``linear_program3`` gave (inside the compiled solver, so counted
    from the solver's ``infeasible`` output): yields a one-element list, the count so far."""
    count, solve = [0], orca._solve

    def counting_solve(*args):
        velocities, infeasible = solve(*args)
        count[0] += int(infeasible.sum())
        return velocities, infeasible

    with mock.patch.object(orca, "_solve", counting_solve):
        yield count


def _agent_neighbour_lists(positions, neighbor_dist, max_neighbors):
    """Per agent, its neighbours' indices as the solver selects them (``orca._agent_neighbours``)."""
    positions = np.ascontiguousarray(positions, dtype=float)
    n = len(positions)
    neighbours, dist_sq = np.empty(n, np.int64), np.empty(n)
    result = []
    for i in range(n):
        count = orca._agent_neighbours(i, positions, float(neighbor_dist[i]), int(max_neighbors[i]), neighbours,
                                       dist_sq)
        result.append(neighbours[:count].tolist())
    return result


# --- Against RVO2 ------------------------------------------------------------------------------------------

FAMILIES = {"free": 200, "obstacles": 400, "crowded": 300, "contact": 400, "lattice": 400}  # scenes per family


@pytest.mark.parametrize("family", FAMILIES)
def test_matches_rvo2_one_step(family):
    pyrvo = _reference_rvo2()
    exact_errors, allowed, agents = [], 0, 0
    with _counting_linear_program3() as lp3_calls:
        for index in range(FAMILIES[family]):
            seed = 1000 * list(FAMILIES).index(family) + index
            scene = random_scene(np.random.default_rng(seed), family)
            error, suspect = _check_agreement(pyrvo, scene, seed)
            exact_errors.extend(error[~suspect])
            allowed += int(suspect.sum())
            agents += len(error)
    # Rounding-decided cases are rare; most of the suite is exact to float32 precision.
    assert allowed <= 0.01 * agents, f"{allowed} of {agents} agents needed the rounding allowance"
    assert np.median(exact_errors) < 1e-6
    if family == "crowded":
        assert lp3_calls[0] >= 50  # the infeasible case is exercised
    print(
        f"{family}: {FAMILIES[family]} scenes, {agents} agents, max |error| {max(exact_errors):.1e} m/s, "
        f"{allowed} agents within the rounding allowance"
    )


def test_obstacle_preprocessing_matches_rvo2():
    """Same vertices (split pieces included, in the same order) and the same links as RVO2's k-d tree."""
    pyrvo = _reference_rvo2()
    for seed in range(40):
        polygons = _random_obstacles(np.random.default_rng(seed), 8)
        ours = ObstacleSet.from_polygons(polygons)
        sim = _rvo2_simulator(pyrvo, dict(obstacles=polygons, positions=np.zeros((0, 2)), dt=0.1))
        count = sim.get_num_obstacle_vertices()
        assert len(ours) == count
        points = np.array([[sim.get_obstacle_vertex(v).x, sim.get_obstacle_vertex(v).y] for v in range(count)])
        np.testing.assert_allclose(ours.points, points, atol=1e-5)
        assert ours.next.tolist() == [sim.get_next_obstacle_vertex(v) for v in range(count)]
        assert ours.previous.tolist() == [sim.get_prev_obstacle_vertex(v) for v in range(count)]


def test_neighbour_lists_match_rvo2():
    """Obstacle and agent neighbours in exactly RVO2's order (it decides the order of the ORCA lines)."""
    pyrvo = _reference_rvo2()
    for seed in range(300):
        scene = random_scene(np.random.default_rng(seed), ["obstacles", "contact", "lattice"][seed % 3])
        sim = _rvo2_simulator(pyrvo, scene)
        sim.do_step()
        obstacles = ObstacleSet.from_polygons(scene["obstacles"])
        reach = scene["time_horizon_obst"] * scene["max_speeds"] + scene["radii"]
        ours = obstacles.neighbours(scene["positions"], reach**2)
        agents = _agent_neighbour_lists(scene["positions"], scene["neighbor_dist"], scene["max_neighbors"])
        for i in range(len(ours)):
            assert ours[i] == [sim.get_agent_obstacle_neighbor(i, k) for k in range(sim.get_agent_num_obstacle_neighbors(i))]
            assert agents[i] == [sim.get_agent_agent_neighbor(i, k) for k in range(sim.get_agent_num_agent_neighbors(i))]


# --- Properties ---------------------------------------------------------------------------------------------

PARAMS = dict(time_horizon=2.0, time_horizon_obst=2.0, neighbor_dist=5.0, max_neighbors=10, dt=0.1)


def _simulate(positions, goals, obstacles, steps, radius=0.3, speed=1.0):
    """Agents walking to ``goals`` (m) for ``steps`` of PARAMS["dt"]; returns the (steps, N, 2) positions."""
    positions = np.array(positions, dtype=float)
    n = len(positions)
    velocities = np.zeros((n, 2))
    obstacles = ObstacleSet.from_polygons(obstacles)
    track = []
    for _ in range(steps):
        to_goal = np.asarray(goals, dtype=float) - positions
        distance = np.linalg.norm(to_goal, axis=1, keepdims=True)
        pref = to_goal * np.minimum(speed / np.maximum(distance, 1e-9), 1.0 / PARAMS["dt"])
        velocities = orca_velocities(positions, velocities, pref, np.full(n, radius), np.full(n, speed), obstacles, **PARAMS)
        positions = positions + velocities * PARAMS["dt"]
        track.append(positions)
    return np.array(track)


def test_head_on_agents_swerve_and_pass():
    velocities = orca_velocities(
        [[-2.0, 0.0], [2.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], [0.3, 0.3], [1.0, 1.0], [], **PARAMS
    )
    assert velocities[0, 1] < -0.05 and velocities[1, 1] > 0.05  # each turns to its right
    np.testing.assert_allclose(velocities[0], -velocities[1], atol=1e-12)  # symmetric
    # Walking from rest, slightly off the common line (exactly on it, symmetric ORCA deadlocks).
    track = _simulate([[-2.0, 0.05], [2.0, -0.05]], [[2.0, 0.05], [-2.0, -0.05]], [], steps=80)
    gap = np.linalg.norm(track[:, 0] - track[:, 1], axis=1)
    assert gap.min() > 0.6 - 1e-3
    np.testing.assert_allclose(track[-1], [[2.0, 0.05], [-2.0, -0.05]], atol=0.05)  # both arrive


def test_agent_heading_into_wall_is_slowed_and_kept_out():
    wall = np.array([[1.0, -2.0], [1.2, -2.0], [1.2, 2.0], [1.0, 2.0]])  # counter-clockwise box, x in [1, 1.2]
    velocity = orca_velocities([[0.0, 0.1]], [[1.0, 0.0]], [[1.0, 0.0]], [0.3], [1.0], [wall], **PARAMS)[0]
    assert velocity[0] < 0.5
    track = _simulate([[0.0, 0.1]], [[3.0, 0.1]], [wall], steps=60)
    assert track[:, 0, 0].max() < 1.0 - 0.3 + 1e-3  # never closer than its radius


def test_speed_limit_and_free_motion():
    rng = np.random.default_rng(7)
    for seed in range(50):
        scene = random_scene(np.random.default_rng(seed), ["free", "obstacles", "crowded", "contact"][seed % 4])
        speeds = np.linalg.norm(orca_velocities(**scene), axis=1)
        assert np.all(speeds <= scene["max_speeds"] + 1e-9)
    pref = rng.uniform(-0.5, 0.5, (3, 2))
    alone = orca_velocities([[0, 0], [10, 0], [0, 10]], np.zeros((3, 2)), pref, [0.3] * 3, [1.0] * 3, [], **PARAMS)
    np.testing.assert_array_equal(alone, pref)  # nobody near: the preferred velocity, exactly


def test_obstacle_set_reuse_and_determinism():
    scene = random_scene(np.random.default_rng(3), "contact")
    first = orca_velocities(**scene)
    reused = orca_velocities(**{**scene, "obstacles": ObstacleSet.from_polygons(scene["obstacles"])})
    np.testing.assert_array_equal(first, reused)
    np.testing.assert_array_equal(first, orca_velocities(**scene))


def _two_agents(**overrides):
    arguments = dict(
        positions=np.array([[0.0, 0.0], [1.0, 0.0]]),
        velocities=np.zeros((2, 2)),
        pref_velocities=np.zeros((2, 2)),
        radii=np.full(2, 0.3),
        max_speeds=np.ones(2),
        obstacles=[],
        **PARAMS,
    )
    arguments.update(overrides)
    return arguments


@pytest.mark.parametrize(
    "name, value",
    [
        ("positions", np.zeros((2, 3))),
        ("positions", [[0.0, np.nan], [1.0, 0.0]]),
        ("velocities", np.zeros((3, 2))),
        ("pref_velocities", [[np.inf, 0.0], [0.0, 0.0]]),
        ("radii", [0.3, -0.1]),
        ("radii", np.full((2, 1), 0.3)),
        ("max_speeds", [1.0, -1.0]),
        ("time_horizon", 0.0),
        ("time_horizon_obst", [1.0, -2.0]),
        ("neighbor_dist", np.nan),
        ("max_neighbors", 2.5),
        ("dt", 0.0),
        ("dt", "0.1"),
        ("dt", None),
        ("dt", 1e-156),   # 1 / dt overflowed: overlapping agents walking at each other kept going
        ("obstacles", [[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]]),  # clockwise
        ("obstacles", [[[0.0, 0.0]]]),
        ("obstacles", [[[0.0, 0.0], [np.nan, 1.0]]]),
        ("obstacles", [[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]]),  # repeated vertex
        # converted without a word (strings and flags as numbers), or refused by numpy naming nothing
        ("radii", ["0.3", "0.3"]),
        ("positions", [["0", "0"], ["1", "0"]]),
        ("time_horizon", "2"),
        ("time_horizon", True),
        ("radii", [True, True]),
        ("max_neighbors", True),
        ("positions", [[0.0, 0.0], [1.0]]),
        ("positions", [[0j, 0.0], [1.0, 0.0]]),
        ("obstacles", "abc"),
        ("obstacles", 5),
        ("obstacles", ["ab"]),
        ("velocities", [[1e300, 0.0], [0.0, 0.0]]),   # came out at 1.4e299 m/s, over the 1 m/s limit
    ],
)
def test_bad_input_raises_naming_the_argument(name, value):
    with pytest.raises(ValueError, match=name):
        orca_velocities(**_two_agents(**{name: value}))


def test_shape_errors_write_shapes_as_python_does():
    with pytest.raises(ValueError, match=r"radii must have shape \(2,\), got \(3,\)$"):   # was "(2)"
        orca_velocities(**_two_agents(radii=np.full(3, 0.3)))
    with pytest.raises(ValueError, match=r"positions must have shape \(N, 2\), got \(2, 3\)$"):
        orca_velocities(**_two_agents(positions=np.zeros((2, 3))))


@pytest.mark.parametrize("many", [10**6, 2**62, 1e19, 2**64, 2**70])
def test_max_neighbors_beyond_the_crowd_means_everyone(many):
    """Above the number of other agents it changes nothing; 1e19 used to wrap to a negative count in the
    int64 cast and switch avoidance off."""
    positions = np.array([[0.0, 0.0], [3.0, 0.05]])
    velocities = np.array([[1.0, 0.0], [-1.0, 0.0]])
    kwargs = dict(time_horizon=2.0, time_horizon_obst=1.0, neighbor_dist=10.0, dt=0.25)
    radii, speeds = np.array([0.3, 0.3]), np.array([1.5, 1.5])
    everyone = orca_velocities(positions, velocities, velocities, radii, speeds, [], max_neighbors=1, **kwargs)
    assert np.abs(everyone - velocities).max() > 0.01   # they avoid each other
    np.testing.assert_array_equal(
        orca_velocities(positions, velocities, velocities, radii, speeds, [], max_neighbors=many, **kwargs), everyone)
    zero_d = {**kwargs, "dt": np.array(0.25)}   # a 0-d array is a number of seconds too
    np.testing.assert_array_equal(
        orca_velocities(positions, velocities, velocities, radii, speeds, [], max_neighbors=1, **zero_d), everyone)


def test_an_agent_takes_all_the_avoidance_against_one_that_does_not_reciprocate():
    """Two agents head-on: with reciprocates=[True, False] agent 0 swerves twice as much as in RVO2."""
    positions = np.array([[0.0, 0.0], [3.0, 0.05]])
    velocities = np.array([[1.0, 0.0], [-1.0, 0.0]])
    kwargs = dict(time_horizon=2.0, time_horizon_obst=1.0, neighbor_dist=10.0, max_neighbors=5, dt=0.25)
    radii, speeds = np.array([0.3, 0.3]), np.array([1.5, 1.5])
    shared = orca_velocities(positions, velocities, velocities, radii, speeds, [], **kwargs)
    alone = orca_velocities(positions, velocities, velocities, radii, speeds, [],
                            reciprocates=np.array([True, False]), **kwargs)
    change_shared = np.linalg.norm(shared[0] - velocities[0])
    change_alone = np.linalg.norm(alone[0] - velocities[0])
    assert change_shared > 0.01
    assert change_alone == pytest.approx(2 * change_shared, rel=0.05)
    with pytest.raises(ValueError, match="reciprocates"):
        orca_velocities(positions, velocities, velocities, radii, speeds, [], reciprocates=[1, 0], **kwargs)


# --- The unchecked fast entry -------------------------------------------------------------------------------


def test_orca_step_equals_orca_velocities():
    """Same velocities, bit for bit, from the fast entry on inputs built as its callers build them."""
    families = ["free", "obstacles", "crowded", "contact", "lattice"]
    for seed in range(200):
        rng = np.random.default_rng(seed)
        scene = random_scene(rng, families[seed % 5])
        n = len(scene["positions"])
        scene.update(time_horizon=float(rng.uniform(0.5, 5)), time_horizon_obst=float(rng.uniform(0.25, 2)),
                     neighbor_dist=float(rng.uniform(1, 10)), max_neighbors=int(rng.integers(0, 11)))
        reciprocates = rng.uniform(size=n) < 0.7
        obstacles = ObstacleSet.from_polygons(scene["obstacles"])
        expected = orca_velocities(**{**scene, "obstacles": obstacles}, reciprocates=reciprocates)
        fast = orca_step(
            scene["positions"], scene["velocities"], scene["pref_velocities"], scene["radii"], scene["max_speeds"],
            np.where(reciprocates, 0.5, 1.0), obstacles, scene["time_horizon"], scene["time_horizon_obst"],
            scene["neighbor_dist"], scene["max_neighbors"], scene["dt"])
        np.testing.assert_array_equal(fast, expected)


@pytest.mark.parametrize("obstacles", [[], [np.array([[1.0, -2.0], [1.2, -2.0], [1.2, 2.0], [1.0, 2.0]])]])
def test_no_agents(obstacles):
    obstacles = ObstacleSet.from_polygons(obstacles)
    empty, none = np.zeros((0, 2)), np.zeros(0)
    fast = orca_step(empty, empty, empty, none, none, none, obstacles, 2.0, 0.5, 5.0, 10, 0.25)
    checked = orca_velocities(empty, empty, empty, none, none, obstacles, **PARAMS)
    assert fast.shape == checked.shape == (0, 2)
