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
agent lines. The per-agent work is in plain Python floats, faster than numpy for problems this small.

RVO2 computes in float32, this port in float64: on the same inputs the two agree to ~1e-6 m/s, except in
cases that rounding decides (several ORCA lines through one point, a nearly infeasible linear program),
where RVO2 itself jumps between answers when its inputs move by a float32 ulp (tests/humans/test_orca.py
measures both).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mjsocial.humans.obstacles import RVO_EPSILON, ObstacleSet

__all__ = ["ObstacleSet", "orca_velocities"]

Line = tuple[float, float, float, float]  # (point x, point y, direction x, direction y), m/s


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
    if not (np.ndim(dt) == 0 and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if not isinstance(obstacles, ObstacleSet):
        obstacles = ObstacleSet.from_polygons(obstacles)
    if reciprocates is None:
        share = [0.5] * n
    else:
        reciprocates = np.asarray(reciprocates)
        if reciprocates.shape != (n,) or reciprocates.dtype != bool:
            raise ValueError(f"reciprocates must be a ({n},) bool array, got {reciprocates.shape} {reciprocates.dtype}")
        share = np.where(reciprocates, 0.5, 1.0).tolist()

    obstacle_range = time_horizon_obst * max_speeds + radii
    obstacle_neighbours = obstacles.neighbours(positions, obstacle_range**2)
    agent_neighbours = _agent_neighbours(positions, neighbor_dist, max_neighbors)

    pos, vel, pref = positions.tolist(), velocities.tolist(), pref_velocities.tolist()
    radius, speed = radii.tolist(), max_speeds.tolist()
    inv_tau, inv_tau_obst = (1.0 / time_horizon).tolist(), (1.0 / time_horizon_obst).tolist()
    inv_dt = 1.0 / float(dt)
    new_velocities = []
    for i in range(n):
        lines = _obstacle_lines(pos[i], vel[i], radius[i], inv_tau_obst[i], obstacle_neighbours[i], obstacles)
        num_obstacle_lines = len(lines)
        for j in agent_neighbours[i]:
            line = _agent_line(pos[i], vel[i], radius[i], pos[j], vel[j], radius[j], inv_tau[i], inv_dt, share[j])
            if line is not None:
                lines.append(line)
        fail, result = _linear_program2(lines, speed[i], pref[i], False)
        if fail < len(lines):
            result = _linear_program3(lines, num_obstacle_lines, fail, speed[i], result)
        new_velocities.append(result)
    return np.array(new_velocities, dtype=float).reshape(n, 2)


# --- Input checks ---------------------------------------------------------------------------------------


def _agent_array(name, value, tail, n=None) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 1 + len(tail) or array.shape[1:] != tail or (n is not None and len(array) != n):
        want = f"({'N' if n is None else n}{''.join(f', {d}' for d in tail)})"
        raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def _per_agent(name, value, n) -> np.ndarray:
    array = np.asarray(value, dtype=float)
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


def _max_neighbors(value, n) -> list[int]:
    array = _nonnegative("max_neighbors", _per_agent("max_neighbors", value, n))
    if np.any(array != np.round(array)):
        raise ValueError(f"max_neighbors must be whole numbers, got {array.tolist()}")
    return array.astype(int).tolist()


# --- Neighbours -----------------------------------------------------------------------------------------


def _agent_neighbours(positions: np.ndarray, neighbor_dist: np.ndarray, max_neighbors: list[int]):
    """Per agent, the indices of its ``max_neighbors`` nearest others at distance < ``neighbor_dist``,
    nearest first, ties by index (RVO2's ``insertAgentNeighbor``, which visits agents in index order when
    there are at most 10 of them; beyond that only exact ties may be ordered differently)."""
    difference = positions[:, None, :] - positions[None, :, :]
    dist_sq = difference[..., 0] ** 2 + difference[..., 1] ** 2
    np.fill_diagonal(dist_sq, np.inf)
    result = []
    for i, k in enumerate(max_neighbors):
        near = np.flatnonzero(dist_sq[i] < neighbor_dist[i] ** 2) if k > 0 else np.empty(0, dtype=int)
        result.append(near[np.argsort(dist_sq[i, near], kind="stable")][:k].tolist())
    return result


# --- ORCA lines -----------------------------------------------------------------------------------------


def _agent_line(p, v, r, p_other, v_other, r_other, inv_tau, inv_dt, share=0.5) -> Line | None:
    """The ORCA half-plane for an agent (position p m, velocity v m/s, radius r m) against another; the
    agent takes ``share`` of the avoidance effort (RVO2: half, 0.5). Already overlapping agents separate
    within one step (1/dt).

    None where the overlap case has no direction (relative velocity exactly relative position / dt): RVO2
    builds a NaN line there, which its linear programs never act on, so leaving it out is the same.
    """
    rel_x, rel_y = p_other[0] - p[0], p_other[1] - p[1]
    rv_x, rv_y = v[0] - v_other[0], v[1] - v_other[1]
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
            return None
        unit_x, unit_y = w_x / w_len, w_y / w_len
        d_x, d_y = unit_y, -unit_x
        scale = combined * inv_dt - w_len
        u_x, u_y = scale * unit_x, scale * unit_y
    return (v[0] + share * u_x, v[1] + share * u_y, d_x, d_y)


def _obstacle_lines(p, v, r, inv_tau, edges: list[int], obstacles: ObstacleSet) -> list[Line]:
    """ORCA half-planes for an agent (position p m, velocity v m/s, radius r m) against obstacle ``edges``
    (start vertices, nearest first); obstacles do not move, so the agent takes all the effort."""
    points, directions = obstacles.point_list, obstacles.direction_list
    nxt, previous, convex = obstacles.next_list, obstacles.previous_list, obstacles.convex_list
    r_sq = r * r
    margin = r * inv_tau
    lines: list[Line] = []
    for first in edges:
        second = nxt[first]
        r1_x, r1_y = points[first][0] - p[0], points[first][1] - p[1]
        r2_x, r2_y = points[second][0] - p[0], points[second][1] - p[1]

        # Skip the edge if earlier lines already exclude its velocity obstacle.
        if any(
            (inv_tau * r1_x - lx) * ly_d - (inv_tau * r1_y - ly) * lx_d - margin >= -RVO_EPSILON
            and (inv_tau * r2_x - lx) * ly_d - (inv_tau * r2_y - ly) * lx_d - margin >= -RVO_EPSILON
            for lx, ly, lx_d, ly_d in lines
        ):
            continue

        dist_sq1 = r1_x * r1_x + r1_y * r1_y
        dist_sq2 = r2_x * r2_x + r2_y * r2_y
        edge_x, edge_y = points[second][0] - points[first][0], points[second][1] - points[first][1]
        s = (-r1_x * edge_x - r1_y * edge_y) / (edge_x * edge_x + edge_y * edge_y)
        foot_x, foot_y = -r1_x - s * edge_x, -r1_y - s * edge_y
        dist_sq_line = foot_x * foot_x + foot_y * foot_y

        # Already colliding: push straight out (ignored at non-convex vertices, which the adjacent
        # edges handle).
        if s < 0.0 and dist_sq1 <= r_sq:
            if convex[first]:
                lines.append((0.0, 0.0, *_normalize(-r1_y, r1_x)))
            continue
        if s > 1.0 and dist_sq2 <= r_sq:
            d2 = directions[second]
            if convex[second] and r2_x * d2[1] - r2_y * d2[0] >= 0.0:
                lines.append((0.0, 0.0, *_normalize(-r2_y, r2_x)))
            continue
        if 0.0 <= s <= 1.0 and dist_sq_line <= r_sq:
            d1 = directions[first]
            lines.append((0.0, 0.0, -d1[0], -d1[1]))
            continue

        # No collision: the legs of the velocity obstacle. Seen obliquely, both legs come from one vertex;
        # at a non-convex vertex the leg extends the cut-off line.
        if s < 0.0 and dist_sq_line <= r_sq:
            if not convex[first]:
                continue
            second = first
            left_leg, right_leg = _tangents(r1_x, r1_y, dist_sq1, r, r_sq)
        elif s > 1.0 and dist_sq_line <= r_sq:
            if not convex[second]:
                continue
            first = second
            left_leg, right_leg = _tangents(r2_x, r2_y, dist_sq2, r, r_sq)
        else:
            d1 = directions[first]
            left_leg = _tangents(r1_x, r1_y, dist_sq1, r, r_sq)[0] if convex[first] else (-d1[0], -d1[1])
            right_leg = _tangents(r2_x, r2_y, dist_sq2, r, r_sq)[1] if convex[second] else d1

        # A leg at a convex vertex may not point into the neighbouring edge: use that edge's cut-off line
        # instead, and add no constraint if the velocity projects on such a "foreign" leg.
        left_foreign = right_foreign = False
        before = directions[previous[first]]
        if convex[first] and left_leg[0] * -before[1] - left_leg[1] * -before[0] >= 0.0:
            left_leg = (-before[0], -before[1])
            left_foreign = True
        after = directions[second]
        if convex[second] and right_leg[0] * after[1] - right_leg[1] * after[0] <= 0.0:
            right_leg = after
            right_foreign = True

        # Cut-off centres, and where the current velocity projects on the truncated velocity obstacle.
        left_x, left_y = inv_tau * (points[first][0] - p[0]), inv_tau * (points[first][1] - p[1])
        right_x, right_y = inv_tau * (points[second][0] - p[0]), inv_tau * (points[second][1] - p[1])
        cut_x, cut_y = right_x - left_x, right_y - left_y
        one_vertex = first == second
        vl_x, vl_y = v[0] - left_x, v[1] - left_y
        vr_x, vr_y = v[0] - right_x, v[1] - right_y
        t = 0.5 if one_vertex else (vl_x * cut_x + vl_y * cut_y) / (cut_x * cut_x + cut_y * cut_y)
        t_left = vl_x * left_leg[0] + vl_y * left_leg[1]
        t_right = vr_x * right_leg[0] + vr_y * right_leg[1]

        # Project on a cut-off circle. (Velocity exactly at its centre: RVO2 builds a NaN line, which its
        # linear programs never act on; we leave it out.)
        if (t < 0.0 and t_left < 0.0) or (one_vertex and t_left < 0.0 and t_right < 0.0):
            if vl_x or vl_y:
                lines.append(_cutoff_circle_line(vl_x, vl_y, left_x, left_y, margin))
            continue
        if t > 1.0 and t_right < 0.0:
            if vr_x or vr_y:
                lines.append(_cutoff_circle_line(vr_x, vr_y, right_x, right_y, margin))
            continue

        inf = math.inf
        dist_sq_cutoff = inf if (t < 0.0 or t > 1.0 or one_vertex) else _sq(vl_x - t * cut_x, vl_y - t * cut_y)
        dist_sq_left = inf if t_left < 0.0 else _sq(vl_x - t_left * left_leg[0], vl_y - t_left * left_leg[1])
        dist_sq_right = inf if t_right < 0.0 else _sq(vr_x - t_right * right_leg[0], vr_y - t_right * right_leg[1])

        if dist_sq_cutoff <= dist_sq_left and dist_sq_cutoff <= dist_sq_right:
            d1 = directions[first]
            lines.append((left_x + margin * d1[1], left_y - margin * d1[0], -d1[0], -d1[1]))
        elif dist_sq_left <= dist_sq_right:
            if not left_foreign:
                d_x, d_y = left_leg
                lines.append((left_x - margin * d_y, left_y + margin * d_x, d_x, d_y))
        elif not right_foreign:
            d_x, d_y = -right_leg[0], -right_leg[1]
            lines.append((right_x - margin * d_y, right_y + margin * d_x, d_x, d_y))
    return lines


def _tangents(rel_x, rel_y, dist_sq, r, r_sq):
    """Unit directions of the left and right tangents from the agent to a disc of radius r (m) centred at
    the relative position (rel_x, rel_y) (m), dist_sq = |rel|² > r²."""
    leg = math.sqrt(dist_sq - r_sq)
    left = ((rel_x * leg - rel_y * r) / dist_sq, (rel_x * r + rel_y * leg) / dist_sq)
    right = ((rel_x * leg + rel_y * r) / dist_sq, (-rel_x * r + rel_y * leg) / dist_sq)
    return left, right


def _cutoff_circle_line(w_x, w_y, centre_x, centre_y, margin) -> Line:
    """The tangent line to the cut-off circle (centre m/s, radius ``margin`` m/s) nearest to velocity
    ``centre + w``."""
    unit_x, unit_y = _normalize(w_x, w_y)
    return (centre_x + margin * unit_x, centre_y + margin * unit_y, unit_y, -unit_x)


def _normalize(x, y):
    length = math.sqrt(x * x + y * y)
    return x / length, y / length


def _sq(x, y):
    return x * x + y * y


# --- Linear programs ------------------------------------------------------------------------------------


def _linear_program1(lines: list[Line], line_no: int, radius: float, opt, direction_opt: bool):
    """Best point on line ``line_no`` within the disc of ``radius`` (m/s) and the half-planes of
    ``lines[:line_no]``; None when they leave nothing. Optimises either the direction ``opt`` (unit) or the
    closeness to the velocity ``opt`` (m/s)."""
    p_x, p_y, d_x, d_y = lines[line_no]
    dot = p_x * d_x + p_y * d_y
    discriminant = dot * dot + radius * radius - (p_x * p_x + p_y * p_y)
    if discriminant < 0.0:
        return None  # The max-speed disc lies wholly outside this half-plane.
    root = math.sqrt(discriminant)
    t_left, t_right = -dot - root, -dot + root
    for q_x, q_y, e_x, e_y in lines[:line_no]:
        denominator = d_x * e_y - d_y * e_x
        numerator = e_x * (p_y - q_y) - e_y * (p_x - q_x)
        if abs(denominator) <= RVO_EPSILON:
            if numerator < 0.0:
                return None  # (Almost) parallel and wholly outside.
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return None
    if direction_opt:
        t = t_right if opt[0] * d_x + opt[1] * d_y > 0.0 else t_left
    else:
        t = min(max(d_x * (opt[0] - p_x) + d_y * (opt[1] - p_y), t_left), t_right)
    return (p_x + t * d_x, p_y + t * d_y)


def _linear_program2(lines: list[Line], radius: float, opt, direction_opt: bool):
    """Best velocity within the disc of ``radius`` (m/s) and all half-planes, built up one line at a time.

    Returns ``(fail, result)``: ``fail == len(lines)`` on success, else the index of the first line that
    could not be satisfied, with the best result before it.
    """
    if direction_opt:
        result = (opt[0] * radius, opt[1] * radius)
    elif opt[0] * opt[0] + opt[1] * opt[1] > radius * radius:
        unit = _normalize(*opt)
        result = (unit[0] * radius, unit[1] * radius)
    else:
        result = (opt[0], opt[1])
    for i, (p_x, p_y, d_x, d_y) in enumerate(lines):
        if d_x * (p_y - result[1]) - d_y * (p_x - result[0]) > 0.0:
            new_result = _linear_program1(lines, i, radius, opt, direction_opt)
            if new_result is None:
                return i, result
            result = new_result
    return len(lines), result


def _linear_program3(lines: list[Line], num_obstacle_lines: int, begin: int, radius: float, result):
    """Infeasible case: keep the first ``num_obstacle_lines`` (obstacle) lines hard and find the velocity
    within the disc of ``radius`` (m/s) that minimises the largest violation of the agent lines, starting
    from ``result`` where ``linear_program2`` failed on line ``begin``."""
    distance = 0.0
    for i in range(begin, len(lines)):
        p_x, p_y, d_x, d_y = lines[i]
        if d_x * (p_y - result[1]) - d_y * (p_x - result[0]) <= distance:
            continue
        # Line i is violated more than the current worst: optimise along the bisectors of line i with each
        # earlier agent line.
        projected = lines[:num_obstacle_lines]
        for q_x, q_y, e_x, e_y in lines[num_obstacle_lines:i]:
            determinant = d_x * e_y - d_y * e_x
            if abs(determinant) <= RVO_EPSILON:
                if d_x * e_x + d_y * e_y > 0.0:
                    continue  # Parallel, same direction.
                point = (0.5 * (p_x + q_x), 0.5 * (p_y + q_y))
            else:
                s = (e_x * (p_y - q_y) - e_y * (p_x - q_x)) / determinant
                point = (p_x + s * d_x, p_y + s * d_y)
            projected.append((*point, *_normalize(e_x - d_x, e_y - d_y)))
        fail, new_result = _linear_program2(projected, radius, (-d_y, d_x), True)
        # Failure can only come from rounding (the current result is feasible): keep the current result.
        if fail == len(projected):
            result = new_result
        distance = d_x * (p_y - result[1]) - d_y * (p_x - result[0])
    return result
