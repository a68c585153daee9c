"""ORCA (optimal reciprocal collision avoidance) velocities for the simulated people.

A line-for-line port of RVO2 2.0.x's ``Agent::computeNewVelocity`` (J. van den Berg, S. J. Guy, J. Snape,
M. C. Lin, D. Manocha, "Reciprocal n-body collision avoidance", ISRR 2009; RVO2 library, Apache-2.0), with
RVO2's neighbour selection. One call is one RVO2 ``doStep`` without the position update: every agent sees
the others' current velocities and gets its new velocity.

Frame and units: MuJoCo world frame (x, y), metres, seconds, m/s.

Each agent builds ORCA half-planes ("lines": a point and a unit direction, the permitted side on the
left), first for nearby obstacle edges, then for its ``max_neighbors`` nearest agents, and solves
``linear_program2`` (the velocity closest to the preferred one within the max-speed disc); when that is
infeasible, ``linear_program3`` keeps the obstacle lines hard and minimises the largest violation of the
agent lines. The per-agent work is compiled with numba (``cache=True``: compiled once per machine, loaded
from the cache in later processes); the lines of one agent live in a preallocated (capacity, 4) array, one
line ``(point x, point y, direction x, direction y)`` (m/s) per row. (numba checks a cached function
against its own file only: after editing the compiled code of `mjsocial.humans.obstacles`, delete the
cache files ``mjsocial/humans/__pycache__/orca.*.nbi`` / ``.nbc``.)

Entry points: :func:`orca_velocities` checks its inputs; :func:`orca_step` is the unchecked fast path for
callers that build valid inputs every control step.

RVO2 computes in float32, this port in float64: on the same inputs the two agree to ~1e-6 m/s, except in
cases that rounding decides (several ORCA lines through one point, a nearly infeasible linear program),
where RVO2 itself jumps between answers when its inputs move by a float32 ulp (tests/humans/test_orca.py
measures both).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from mjsocial.checks import is_finite, real_array
from mjsocial.humans.obstacles import RVO_EPSILON, ObstacleSet, query_obstacle_tree

__all__ = ["ObstacleSet", "orca_step", "orca_velocities"]


def orca_velocities(
    positions,
    velocities,
    pref_velocities,
    radii,
    max_speeds,
    obstacles: ObstacleSet | Sequence,
    *,
    time_horizon,
    time_horizon_obst,
    neighbor_dist,
    max_neighbors,
    dt: float,
    reciprocates=None,
) -> np.ndarray:
    """New velocities of N agents, as RVO2's ``computeNewVelocity`` gives them.

    Args:
      positions: (N, 2) agent centres, m.
      velocities: (N, 2) current velocities, m/s.
      pref_velocities: (N, 2) preferred velocities, m/s.
      radii: (N,) agent radii, m, >= 0.
      max_speeds: (N,) speed limits, m/s, >= 0.
      obstacles: an :class:`ObstacleSet`, or a sequence of counter-clockwise (M, 2) polygons in metres
        (preprocessed on every call: build an ObstacleSet once when calling repeatedly).
      time_horizon: s, > 0, how far ahead agent-agent collisions are avoided (scalar or (N,)).
      time_horizon_obst: s, > 0, the same for obstacles (scalar or (N,)).
      neighbor_dist: m, >= 0, other agents closer than this are considered (scalar or (N,)).
      max_neighbors: how many of the nearest agents are considered (int >= 0, scalar or (N,)).
      dt: s, > 0, the simulation step; agents already overlapping resolve the overlap within it.
      reciprocates: (N,) bool, whether each agent does its half of the avoidance (default: all, as in
        RVO2). An agent avoiding one that does not (a robot driven by a policy) takes all of it.

    Returns:
      (N, 2) new velocities, m/s.

    Raises:
      ValueError naming the argument on wrong shapes, non-finite values or out-of-range values.
    """
    positions = _agent_array("positions", positions, (2,))
    n = len(positions)
    velocities = _agent_array("velocities", velocities, (2,), n)
    pref_velocities = _agent_array("pref_velocities", pref_velocities, (2,), n)
    radii = _nonnegative("radii", _agent_array("radii", radii, (), n))
    max_speeds = _nonnegative("max_speeds", _agent_array("max_speeds", max_speeds, (), n))
    time_horizon = _positive("time_horizon", _per_agent("time_horizon", time_horizon, n))
    time_horizon_obst = _positive("time_horizon_obst", _per_agent("time_horizon_obst", time_horizon_obst, n))
    neighbor_dist = _nonnegative("neighbor_dist", _per_agent("neighbor_dist", neighbor_dist, n))
    max_neighbors = _max_neighbors(max_neighbors, n)
    if not (np.ndim(dt) == 0 and not isinstance(dt, (str, bytes)) and is_finite(np.asarray(dt).item())
            and dt >= _SHORTEST_DT):
        raise ValueError(f"dt must be a number of seconds >= {_SHORTEST_DT:g}, got {dt!r}")
    if not isinstance(obstacles, ObstacleSet):
        obstacles = ObstacleSet.from_polygons(obstacles)
    if reciprocates is None:
        share = np.full(n, 0.5)
    else:
        reciprocates = np.asarray(reciprocates)
        if reciprocates.shape != (n,) or reciprocates.dtype != bool:
            raise ValueError(f"reciprocates must be a ({n},) bool array, got {reciprocates.shape} {reciprocates.dtype}")
        share = np.where(reciprocates, 0.5, 1.0)
    # The same compiled solver as orca_step, with per-agent parameters.
    return _solve(positions, velocities, pref_velocities, radii, max_speeds, share, time_horizon,
                  time_horizon_obst, neighbor_dist, max_neighbors, float(dt), *obstacle_arrays(obstacles))[0]


def orca_step(positions, velocities, pref_velocities, radii, max_speeds, share, obstacles, time_horizon,
              time_horizon_obst, neighbor_dist, max_neighbors, dt) -> np.ndarray:
    """:func:`orca_velocities` without input checks, for callers that build valid inputs themselves (the
    crowd, every control step). Nothing is checked: wrong shapes, dtypes or values give wrong results or
    errors from deep inside. Same results as :func:`orca_velocities`, bit for bit.

    Args:
      positions, velocities, pref_velocities: (N, 2) C-contiguous float64 arrays: m, m/s, m/s (N may be 0).
      radii, max_speeds: (N,) float64 arrays: m (>= 0), m/s (>= 0).
      share: (N,) float64, the share of the avoidance that agent j's neighbours take against it: 0.5 if j
        reciprocates (RVO2), 1.0 if not (``orca_velocities``' ``reciprocates``).
      obstacles: an :class:`ObstacleSet`.
      time_horizon, time_horizon_obst: s (> 0), neighbor_dist: m (>= 0), max_neighbors: int (>= 0), dt: s
        (> 0): scalars, the same for every agent.

    Returns:
      (N, 2) new velocities, m/s.
    """
    return solve_uniform(positions, velocities, pref_velocities, radii, max_speeds, share, float(time_horizon),
                         float(time_horizon_obst), float(neighbor_dist), int(max_neighbors), float(dt),
                         *obstacle_arrays(obstacles))


def obstacle_arrays(obstacles: ObstacleSet) -> tuple:
    """The arrays of ``obstacles`` as the compiled solver (`solve_uniform`) takes them."""
    return (obstacles.points, obstacles.next, obstacles.previous, obstacles.directions, obstacles.convex,
            obstacles.tree_root, obstacles.tree_left, obstacles.tree_right)


# --- Input checks ---------------------------------------------------------------------------------------


#: Input magnitudes beyond this overflow the solver's squares (a 1e300 m/s velocity came out at 1.4e299 m/s,
#: over a 1 m/s speed limit).
_LARGEST = 1e150
#: s; 1 / dt scales the collision constraint: below about 1e-155 s it overflowed, and two overlapping agents
#: walking at each other kept going.
_SHORTEST_DT = 1e-9


def _agent_array(name, value, tail, n=None) -> np.ndarray:
    array = real_array(name, value)
    if array.ndim != 1 + len(tail) or array.shape[1:] != tail or (n is not None and len(array) != n):
        dims = ["N" if n is None else str(n), *map(str, tail)]
        want = f"({', '.join(dims)}{',' if len(dims) == 1 else ''})"
        raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    if np.any(np.abs(array) > _LARGEST):
        raise ValueError(f"{name} must lie within ±{_LARGEST:g} (SI units), got {array.tolist()}")
    return np.ascontiguousarray(array)


def _per_agent(name, value, n) -> np.ndarray:
    array = real_array(name, value)
    if array.ndim == 0:
        array = np.full(n, float(array))
    return _agent_array(name, array, (), n)


def _nonnegative(name, array) -> np.ndarray:
    if np.any(array < 0):
        raise ValueError(f"{name} must be >= 0, got {array.tolist()}")
    return array


def _positive(name, array) -> np.ndarray:
    if np.any(array <= 0):
        raise ValueError(f"{name} must be > 0, got {array.tolist()}")
    return array


def _max_neighbors(value, n) -> np.ndarray:
    array = _nonnegative("max_neighbors", _per_agent("max_neighbors", value, n))
    if np.any(array != np.round(array)):
        raise ValueError(f"max_neighbors must be whole numbers, got {array.tolist()}")
    return np.minimum(array, n).astype(np.int64)   # more than the N - 1 others changes nothing (and 1e19 wraps)


# --- The solver (compiled) ------------------------------------------------------------------------------


@numba.njit(cache=True)
def solve_uniform(positions, velocities, pref_velocities, radii, max_speeds, share, time_horizon,
                  time_horizon_obst, neighbor_dist, max_neighbors, dt, points, next_vertex, previous, directions,
                  convex, tree_root, tree_left, tree_right):
    """:func:`_solve`'s velocities with scalar parameters, the same for every agent: :func:`orca_step`
    compiled, for compiled callers (the crowd step), with the obstacles as `obstacle_arrays`."""
    n = len(positions)
    return _solve(positions, velocities, pref_velocities, radii, max_speeds, share, np.full(n, time_horizon),
                  np.full(n, time_horizon_obst), np.full(n, neighbor_dist), np.full(n, max_neighbors, np.int64),
                  dt, points, next_vertex, previous, directions, convex, tree_root, tree_left, tree_right)[0]


@numba.njit(cache=True)
def _solve(positions, velocities, pref_velocities, radii, max_speeds, share, time_horizon, time_horizon_obst,
           neighbor_dist, max_neighbors, dt, points, next_vertex, previous, directions, convex, tree_root,
           tree_left, tree_right):
    """RVO2's ``computeNeighbors`` + ``computeNewVelocity`` for every agent.

    Arguments as :func:`orca_step`'s, except: ``time_horizon``, ``time_horizon_obst``, ``neighbor_dist``
    (N,) float64 and ``max_neighbors`` (N,) int64 per agent, and the obstacles as their arrays (see
    :class:`ObstacleSet`; ``next_vertex`` is its ``next``).

    Returns:
      ``(velocities, infeasible)``: (N, 2) new velocities (m/s), and (N,) bool, where
      ``linear_program2`` failed and ``linear_program3`` gave the velocity.
    """
    n, num_vertices = len(positions), len(points)
    new_velocities = np.empty((n, 2))
    infeasible = np.zeros(n, dtype=np.bool_)
    # Each edge gives at most one obstacle line, each other agent at most one agent line.
    lines = np.empty((num_vertices + n, 4))
    projected = np.empty((num_vertices + n, 4))  # linear_program3's lines
    edges, edge_dist_sq = np.empty(num_vertices, np.int64), np.empty(num_vertices)  # obstacle neighbours
    stack = np.empty(num_vertices, np.int64)  # query_obstacle_tree's
    neighbours, neighbour_dist_sq = np.empty(n, np.int64), np.empty(n)
    inv_dt = 1.0 / dt
    for i in range(n):
        x, y, v_x, v_y = positions[i, 0], positions[i, 1], velocities[i, 0], velocities[i, 1]
        r = radii[i]
        obstacle_range = time_horizon_obst[i] * max_speeds[i] + r
        num_edges = query_obstacle_tree(x, y, obstacle_range * obstacle_range, points, next_vertex, tree_root,
                                        tree_left, tree_right, edges, edge_dist_sq, stack)
        num_lines = _obstacle_lines(lines, x, y, v_x, v_y, r, 1.0 / time_horizon_obst[i], edges, num_edges,
                                    points, next_vertex, previous, directions, convex)
        num_obstacle_lines = num_lines
        num_neighbours = _agent_neighbours(i, positions, neighbor_dist[i], max_neighbors[i], neighbours,
                                           neighbour_dist_sq)
        inv_tau = 1.0 / time_horizon[i]
        for k in range(num_neighbours):
            j = neighbours[k]
            ok, p_x, p_y, d_x, d_y = _agent_line(x, y, v_x, v_y, r, positions[j, 0], positions[j, 1],
                                                 velocities[j, 0], velocities[j, 1], radii[j], inv_tau, inv_dt,
                                                 share[j])
            if ok:
                num_lines = _put(lines, num_lines, p_x, p_y, d_x, d_y)
        fail, result_x, result_y = _linear_program2(lines, num_lines, max_speeds[i], pref_velocities[i, 0],
                                                    pref_velocities[i, 1], False)
        if fail < num_lines:
            infeasible[i] = True
            result_x, result_y = _linear_program3(lines, num_lines, num_obstacle_lines, fail, max_speeds[i],
                                                  result_x, result_y, projected)
        new_velocities[i, 0], new_velocities[i, 1] = result_x, result_y
    return new_velocities, infeasible


# --- Neighbours -----------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _agent_neighbours(i, positions, neighbor_dist, max_neighbors, neighbours, dist_sqs):
    """RVO2's ``insertAgentNeighbor`` over the others in index order (the order of RVO2's agent tree when
    there are at most 10 agents; beyond that, where distances tie exactly at the ``max_neighbors`` cut-off,
    RVO2's tree order may keep other neighbours than index order, and the velocities differ): agent ``i``'s
    ``max_neighbors`` nearest others at distance < ``neighbor_dist`` (m), nearest first, ties by index.

    Writes their indices to ``neighbours[:count]`` and squared distances (m²) to ``dist_sqs[:count]``
    (scratch arrays of at least N entries); returns ``count``.
    """
    count = 0
    if max_neighbors <= 0:
        return count
    range_sq = neighbor_dist * neighbor_dist
    for j in range(len(positions)):
        if j == i:
            continue
        rel_x, rel_y = positions[i, 0] - positions[j, 0], positions[i, 1] - positions[j, 1]
        dist_sq = rel_x * rel_x + rel_y * rel_y
        if dist_sq < range_sq:
            if count < max_neighbors:
                count += 1
            k = count - 1  # when full, the farthest drops out
            while k != 0 and dist_sq < dist_sqs[k - 1]:
                neighbours[k], dist_sqs[k] = neighbours[k - 1], dist_sqs[k - 1]
                k -= 1
            neighbours[k], dist_sqs[k] = j, dist_sq
            if count == max_neighbors:
                range_sq = dist_sqs[count - 1]
    return count


# --- ORCA lines -----------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _agent_line(p_x, p_y, v_x, v_y, r, other_x, other_y, other_v_x, other_v_y, r_other, inv_tau, inv_dt, share):
    """The ORCA half-plane for an agent (position p m, velocity v m/s, radius r m) against another; the
    agent takes ``share`` of the avoidance effort (RVO2: half, 0.5). Already overlapping agents separate
    within one step (1/dt).

    Returns ``(ok, point x, point y, direction x, direction y)``. Not ok where the overlap case has no
    direction (relative velocity exactly relative position / dt): RVO2 builds a NaN line there, which its
    linear programs never act on, so leaving it out is the same.
    """
    rel_x, rel_y = other_x - p_x, other_y - p_y
    rv_x, rv_y = v_x - other_v_x, v_y - other_v_y
    dist_sq = rel_x * rel_x + rel_y * rel_y
    combined = r + r_other
    combined_sq = combined * combined
    if dist_sq > combined_sq:
        w_x, w_y = rv_x - inv_tau * rel_x, rv_y - inv_tau * rel_y  # from cut-off centre to relative velocity
        w_sq = w_x * w_x + w_y * w_y
        dot = w_x * rel_x + w_y * rel_y
        if dot < 0.0 and dot * dot > combined_sq * w_sq:
            # Project on the cut-off circle.
            w_len = math.sqrt(w_sq)
            unit_x, unit_y = w_x / w_len, w_y / w_len
            d_x, d_y = unit_y, -unit_x
            scale = combined * inv_tau - w_len
            u_x, u_y = scale * unit_x, scale * unit_y
        else:
            # Project on the nearer leg.
            leg = math.sqrt(dist_sq - combined_sq)
            if rel_x * w_y - rel_y * w_x > 0.0:
                d_x = (rel_x * leg - rel_y * combined) / dist_sq
                d_y = (rel_x * combined + rel_y * leg) / dist_sq
            else:
                d_x = -(rel_x * leg + rel_y * combined) / dist_sq
                d_y = -(-rel_x * combined + rel_y * leg) / dist_sq
            along = rv_x * d_x + rv_y * d_y
            u_x, u_y = along * d_x - rv_x, along * d_y - rv_y
    else:
        # Collision: project on the cut-off circle of time dt.
        w_x, w_y = rv_x - inv_dt * rel_x, rv_y - inv_dt * rel_y
        w_len = math.sqrt(w_x * w_x + w_y * w_y)
        if w_len == 0.0:
            return False, 0.0, 0.0, 0.0, 0.0
        unit_x, unit_y = w_x / w_len, w_y / w_len
        d_x, d_y = unit_y, -unit_x
        scale = combined * inv_dt - w_len
        u_x, u_y = scale * unit_x, scale * unit_y
    return True, v_x + share * u_x, v_y + share * u_y, d_x, d_y


@numba.njit(cache=True)
def _obstacle_lines(lines, p_x, p_y, v_x, v_y, r, inv_tau, edges, num_edges, points, next_vertex, previous,
                    directions, convex):
    """ORCA half-planes for an agent (position p m, velocity v m/s, radius r m) against obstacle edges
    ``edges[:num_edges]`` (start vertices, nearest first); obstacles do not move, so the agent takes all the
    effort. Writes the lines to the first rows of ``lines``; returns how many."""
    r_sq = r * r
    margin = r * inv_tau
    count = 0
    for e in range(num_edges):
        first = edges[e]
        second = next_vertex[first]
        r1_x, r1_y = points[first, 0] - p_x, points[first, 1] - p_y
        r2_x, r2_y = points[second, 0] - p_x, points[second, 1] - p_y

        # Skip the edge if earlier lines already exclude its velocity obstacle.
        covered = False
        for k in range(count):
            l_x, l_y, l_d_x, l_d_y = lines[k, 0], lines[k, 1], lines[k, 2], lines[k, 3]
            if ((inv_tau * r1_x - l_x) * l_d_y - (inv_tau * r1_y - l_y) * l_d_x - margin >= -RVO_EPSILON
                    and (inv_tau * r2_x - l_x) * l_d_y - (inv_tau * r2_y - l_y) * l_d_x - margin >= -RVO_EPSILON):
                covered = True
                break
        if covered:
            continue

        dist_sq1 = r1_x * r1_x + r1_y * r1_y
        dist_sq2 = r2_x * r2_x + r2_y * r2_y
        edge_x, edge_y = points[second, 0] - points[first, 0], points[second, 1] - points[first, 1]
        s = (-r1_x * edge_x - r1_y * edge_y) / (edge_x * edge_x + edge_y * edge_y)
        foot_x, foot_y = -r1_x - s * edge_x, -r1_y - s * edge_y
        dist_sq_line = foot_x * foot_x + foot_y * foot_y

        # Already colliding: push straight out (ignored at non-convex vertices, which the adjacent
        # edges handle).
        if s < 0.0 and dist_sq1 <= r_sq:
            if convex[first]:
                d_x, d_y = _normalize(-r1_y, r1_x)
                count = _put(lines, count, 0.0, 0.0, d_x, d_y)
            continue
        if s > 1.0 and dist_sq2 <= r_sq:
            if convex[second] and r2_x * directions[second, 1] - r2_y * directions[second, 0] >= 0.0:
                d_x, d_y = _normalize(-r2_y, r2_x)
                count = _put(lines, count, 0.0, 0.0, d_x, d_y)
            continue
        if 0.0 <= s <= 1.0 and dist_sq_line <= r_sq:
            count = _put(lines, count, 0.0, 0.0, -directions[first, 0], -directions[first, 1])
            continue

        # No collision: the legs of the velocity obstacle. Seen obliquely, both legs come from one vertex;
        # at a non-convex vertex the leg extends the cut-off line.
        if s < 0.0 and dist_sq_line <= r_sq:
            if not convex[first]:
                continue
            second = first
            left_x, left_y, right_x, right_y = _tangents(r1_x, r1_y, dist_sq1, r, r_sq)
        elif s > 1.0 and dist_sq_line <= r_sq:
            if not convex[second]:
                continue
            first = second
            left_x, left_y, right_x, right_y = _tangents(r2_x, r2_y, dist_sq2, r, r_sq)
        else:
            if convex[first]:
                left_x, left_y = _tangents(r1_x, r1_y, dist_sq1, r, r_sq)[:2]
            else:
                left_x, left_y = -directions[first, 0], -directions[first, 1]
            if convex[second]:
                right_x, right_y = _tangents(r2_x, r2_y, dist_sq2, r, r_sq)[2:]
            else:
                right_x, right_y = directions[first, 0], directions[first, 1]

        # A leg at a convex vertex may not point into the neighbouring edge: use that edge's cut-off line
        # instead, and add no constraint if the velocity projects on such a "foreign" leg.
        left_foreign = right_foreign = False
        before_x, before_y = directions[previous[first], 0], directions[previous[first], 1]
        if convex[first] and left_x * -before_y - left_y * -before_x >= 0.0:
            left_x, left_y = -before_x, -before_y
            left_foreign = True
        after_x, after_y = directions[second, 0], directions[second, 1]
        if convex[second] and right_x * after_y - right_y * after_x <= 0.0:
            right_x, right_y = after_x, after_y
            right_foreign = True

        # Cut-off centres, and where the current velocity projects on the truncated velocity obstacle.
        c_left_x, c_left_y = inv_tau * (points[first, 0] - p_x), inv_tau * (points[first, 1] - p_y)
        c_right_x, c_right_y = inv_tau * (points[second, 0] - p_x), inv_tau * (points[second, 1] - p_y)
        cut_x, cut_y = c_right_x - c_left_x, c_right_y - c_left_y
        one_vertex = first == second
        vl_x, vl_y = v_x - c_left_x, v_y - c_left_y
        vr_x, vr_y = v_x - c_right_x, v_y - c_right_y
        t = 0.5 if one_vertex else (vl_x * cut_x + vl_y * cut_y) / (cut_x * cut_x + cut_y * cut_y)
        t_left = vl_x * left_x + vl_y * left_y
        t_right = vr_x * right_x + vr_y * right_y

        # Project on a cut-off circle. (Velocity exactly at its centre: RVO2 builds a NaN line, which its
        # linear programs never act on; we leave it out.)
        if (t < 0.0 and t_left < 0.0) or (one_vertex and t_left < 0.0 and t_right < 0.0):
            if vl_x != 0.0 or vl_y != 0.0:
                count = _put(lines, count, *_cutoff_circle_line(vl_x, vl_y, c_left_x, c_left_y, margin))
            continue
        if t > 1.0 and t_right < 0.0:
            if vr_x != 0.0 or vr_y != 0.0:
                count = _put(lines, count, *_cutoff_circle_line(vr_x, vr_y, c_right_x, c_right_y, margin))
            continue

        inf = math.inf
        dist_sq_cutoff = inf if (t < 0.0 or t > 1.0 or one_vertex) else _sq(vl_x - t * cut_x, vl_y - t * cut_y)
        dist_sq_left = inf if t_left < 0.0 else _sq(vl_x - t_left * left_x, vl_y - t_left * left_y)
        dist_sq_right = inf if t_right < 0.0 else _sq(vr_x - t_right * right_x, vr_y - t_right * right_y)

        if dist_sq_cutoff <= dist_sq_left and dist_sq_cutoff <= dist_sq_right:
            d1_x, d1_y = directions[first, 0], directions[first, 1]
            count = _put(lines, count, c_left_x + margin * d1_y, c_left_y - margin * d1_x, -d1_x, -d1_y)
        elif dist_sq_left <= dist_sq_right:
            if not left_foreign:
                count = _put(lines, count, c_left_x - margin * left_y, c_left_y + margin * left_x, left_x, left_y)
        elif not right_foreign:
            d_x, d_y = -right_x, -right_y
            count = _put(lines, count, c_right_x - margin * d_y, c_right_y + margin * d_x, d_x, d_y)
    return count


@numba.njit(cache=True)
def _put(lines, count, p_x, p_y, d_x, d_y):
    """Write the line (point m/s, unit direction) to row ``count`` of ``lines``; returns ``count + 1``."""
    lines[count, 0], lines[count, 1], lines[count, 2], lines[count, 3] = p_x, p_y, d_x, d_y
    return count + 1


@numba.njit(cache=True)
def _tangents(rel_x, rel_y, dist_sq, r, r_sq):
    """Unit directions ``(left x, left y, right x, right y)`` of the left and right tangents from the agent
    to a disc of radius r (m) centred at the relative position (rel_x, rel_y) (m), dist_sq = |rel|² > r²."""
    leg = math.sqrt(dist_sq - r_sq)
    return ((rel_x * leg - rel_y * r) / dist_sq, (rel_x * r + rel_y * leg) / dist_sq,
            (rel_x * leg + rel_y * r) / dist_sq, (-rel_x * r + rel_y * leg) / dist_sq)


@numba.njit(cache=True)
def _cutoff_circle_line(w_x, w_y, centre_x, centre_y, margin):
    """The tangent line to the cut-off circle (centre m/s, radius ``margin`` m/s) nearest to velocity
    ``centre + w``."""
    unit_x, unit_y = _normalize(w_x, w_y)
    return centre_x + margin * unit_x, centre_y + margin * unit_y, unit_y, -unit_x


@numba.njit(cache=True)
def _normalize(x, y):
    length = math.sqrt(x * x + y * y)
    return x / length, y / length


@numba.njit(cache=True)
def _sq(x, y):
    return x * x + y * y


# --- Linear programs ------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _linear_program1(lines, line_no, radius, opt_x, opt_y, direction_opt):
    """Best point on line ``line_no`` within the disc of ``radius`` (m/s) and the half-planes of
    ``lines[:line_no]``. Optimises either the direction ``opt`` (unit) or the closeness to the velocity
    ``opt`` (m/s). Returns ``(ok, x, y)``; not ok when they leave nothing."""
    p_x, p_y, d_x, d_y = lines[line_no, 0], lines[line_no, 1], lines[line_no, 2], lines[line_no, 3]
    dot = p_x * d_x + p_y * d_y
    discriminant = dot * dot + radius * radius - (p_x * p_x + p_y * p_y)
    if discriminant < 0.0:
        return False, 0.0, 0.0  # The max-speed disc lies wholly outside this half-plane.
    root = math.sqrt(discriminant)
    t_left, t_right = -dot - root, -dot + root
    for k in range(line_no):
        q_x, q_y, e_x, e_y = lines[k, 0], lines[k, 1], lines[k, 2], lines[k, 3]
        denominator = d_x * e_y - d_y * e_x
        numerator = e_x * (p_y - q_y) - e_y * (p_x - q_x)
        if abs(denominator) <= RVO_EPSILON:
            if numerator < 0.0:
                return False, 0.0, 0.0  # (Almost) parallel and wholly outside.
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = t if t < t_right else t_right  # min(t_right, t)
        else:
            t_left = t if t > t_left else t_left  # max(t_left, t)
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        t = t_right if opt_x * d_x + opt_y * d_y > 0.0 else t_left
    else:
        # Clamp the projection of opt to [t_left, t_right].
        t = d_x * (opt_x - p_x) + d_y * (opt_y - p_y)
        t = t_left if t_left > t else t
        t = t_right if t_right < t else t
    return True, p_x + t * d_x, p_y + t * d_y


@numba.njit(cache=True)
def _linear_program2(lines, num_lines, radius, opt_x, opt_y, direction_opt):
    """Best velocity within the disc of ``radius`` (m/s) and the half-planes ``lines[:num_lines]``, built up
    one line at a time.

    Returns ``(fail, x, y)``: ``fail == num_lines`` on success, else the index of the first line that could
    not be satisfied, with the best result before it.
    """
    if direction_opt:
        result_x, result_y = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        unit_x, unit_y = _normalize(opt_x, opt_y)
        result_x, result_y = unit_x * radius, unit_y * radius
    else:
        result_x, result_y = opt_x, opt_y
    for i in range(num_lines):
        p_x, p_y, d_x, d_y = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if d_x * (p_y - result_y) - d_y * (p_x - result_x) > 0.0:
            ok, new_x, new_y = _linear_program1(lines, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, result_x, result_y
            result_x, result_y = new_x, new_y
    return num_lines, result_x, result_y


@numba.njit(cache=True)
def _linear_program3(lines, num_lines, num_obstacle_lines, begin, radius, result_x, result_y, projected):
    """Infeasible case: keep the first ``num_obstacle_lines`` (obstacle) lines hard and find the velocity
    within the disc of ``radius`` (m/s) that minimises the largest violation of the agent lines, starting
    from ``result`` where ``linear_program2`` failed on line ``begin``. ``projected``: scratch lines, as many
    rows as ``lines``. Returns the velocity ``(x, y)``, m/s."""
    distance = 0.0
    projected[:num_obstacle_lines] = lines[:num_obstacle_lines]
    for i in range(begin, num_lines):
        p_x, p_y, d_x, d_y = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if d_x * (p_y - result_y) - d_y * (p_x - result_x) <= distance:
            continue
        # Line i is violated more than the current worst: optimise along the bisectors of line i with each
        # earlier agent line.
        num_projected = num_obstacle_lines
        for k in range(num_obstacle_lines, i):
            q_x, q_y, e_x, e_y = lines[k, 0], lines[k, 1], lines[k, 2], lines[k, 3]
            determinant = d_x * e_y - d_y * e_x
            if abs(determinant) <= RVO_EPSILON:
                if d_x * e_x + d_y * e_y > 0.0:
                    continue  # Parallel, same direction.
                point_x, point_y = 0.5 * (p_x + q_x), 0.5 * (p_y + q_y)
            else:
                s = (e_x * (p_y - q_y) - e_y * (p_x - q_x)) / determinant
                point_x, point_y = p_x + s * d_x, p_y + s * d_y
            num_projected = _put(projected, num_projected, point_x, point_y, *_normalize(e_x - d_x, e_y - d_y))
        fail, new_x, new_y = _linear_program2(projected, num_projected, radius, -d_y, d_x, True)
        # Failure can only come from rounding (the current result is feasible): keep the current result.
        if fail == num_projected:
            result_x, result_y = new_x, new_y
        distance = d_x * (p_y - result_y) - d_y * (p_x - result_x)
    return result_x, result_y
