"""Planning layer: threat map, space-time RRT*, smoothing/SQP, replanning and fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from specfuse.plan import (
    CostWeights,
    FlightLimits,
    Goal,
    Planner,
    PlannerConfig,
    RrtConfig,
    SpaceTimeRrtStar,
    ThreatMap,
    Trajectory,
    VesselGeometry,
    check_trajectory,
    motor_thrust_n,
    polyline_cost,
)

LIMITS = FlightLimits()
DETERMINISTIC = RrtConfig(time_budget_s=math.inf)
"""Iteration limits only, so a seed fixes the search whatever the machine's speed."""
PLANNER = PlannerConfig(rrt=DETERMINISTIC, time_budget_s=math.inf, replan_search_budget_s=math.inf)


def _vessel(t0: float = 0.0, phase: float = 0.0, horizon_s: float = 20.0) -> tuple[ThreatMap, Goal]:
    """A USV steaming east at 1 m/s, heaving and rolling gently, with growing forecast sigma."""
    t = t0 + np.arange(0.0, horizon_s + 1e-9, 0.1)
    cg = np.column_stack([1.0 * t, 0.0 * t, 0.3 + 0.25 * np.sin(t + phase)])
    att = np.column_stack([0.06 * np.sin(0.9 * t + phase), 0.03 * np.sin(1.1 * t + 1.0), 0.01 * np.sin(0.5 * t)])
    tau = t - t0
    std = np.column_stack([0.02 + 0.02 * tau] * 3 + [0.005 + 0.002 * tau] * 3)
    threats = ThreatMap.from_forecast(t, cg, att, std, VesselGeometry())
    return threats, Goal.above_pad(threats, 1.5, 0.3, t0 + 1.0, t0 + 18.0)


MAST_START = np.array([8.0, 0.0, 1.6])
"""Ahead of the bow, below the mast top: the straight line to the pad runs through the mast."""


def _dense_min_clearance(threats: ThreatMap, path: np.ndarray, n: int = 200) -> float:
    c = threats.sweep(path[:-1, 1:], path[:-1, 0], path[1:, 1:], path[1:, 0], n)
    return float(c.min())


# -- threat map --------------------------------------------------------------------------
def test_clearance_matches_hand_computed_box_and_capsule():
    box = (np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0]))
    capsule = (np.array([10.0, 0.0, 0.0]), np.array([10.0, 0.0, 2.0]), 0.5)
    tm = ThreatMap.static(boxes=[box], capsules=[capsule])
    pts = np.array([
        [3.0, 0.0, 0.0],    # 2 m off the +x face (capsule 7 m away)
        [2.0, 3.0, 0.0],    # off an edge: sqrt(1 + 1)
        [0.5, 0.0, 0.0],    # inside: 0.5 m to the nearest face
        [12.0, 0.0, 1.0],   # beside the capsule's axis: 2 - 0.5
        [10.0, 0.0, 4.0],   # above its top end: 2 - 0.5
        [7.0, 0.0, 0.0],    # between the two: 6 m to the box, 3 - 0.5 to the capsule
    ])  # fmt: skip
    expected = np.array([2.0, math.sqrt(2.0), -0.5, 1.5, 1.5, 2.5])
    np.testing.assert_allclose(tm.clearance(pts, 0.0), expected, atol=1e-12)
    inflated = ThreatMap.static(boxes=[box], capsules=[capsule], margin_m=0.2)
    np.testing.assert_allclose(inflated.clearance(pts, 0.0), expected - 0.2, atol=1e-12)
    c, g = tm.clearance_gradient(pts[[0, 3]], 0.0)
    np.testing.assert_allclose(g, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-3)  # forward differences


def test_clearance_follows_the_deck_pose_and_its_uncertainty():
    geo = VesselGeometry(fixtures=())
    times = np.linspace(0.0, 1.0, 51)  # a forecast's spacing: 20 ms
    s = times[:, None]
    cg = (1 - s) * np.array([0.0, 0.0, 0.3]) + s * np.array([2.0, 1.0, 0.5])
    att = s * np.array([0.1, -0.05, 0.5 * math.pi])
    tm = ThreatMap.from_forecast(times, cg, att, None, geo, margin_m=0.0, floor_z_m=-50.0)
    top = geo.pad_offset_m[2]
    # A body point 1 m above the deck, 2 m forward of the CG, stays 1 m clear whatever the pose...
    body = np.array([2.0, 0.0, top + 1.0])
    for t in (0.0, 0.5, 1.0):
        p = tm.body_to_world(body, np.array([t]))
        np.testing.assert_allclose(tm.clearance(p, t), [1.0], atol=1e-4)
    # ...while a fixed world point is 1 m above the deck at t = 0 and, once the hull has turned
    # north and moved away, 1.5 m beyond its side.
    p0 = np.array([[2.0, 0.0, 0.3 + top + 1.0]])
    assert tm.clearance(p0, 0.0)[0] == pytest.approx(1.0, abs=1e-9)
    flat = ThreatMap.from_forecast(times, cg, att * [0, 0, 1], None, geo, margin_m=0.0, floor_z_m=-50.0)
    # Hull beam 2.2 m now along x centred at x = 2: the point (4.6, 1, z) is 2.6 - 1.1 = 1.5 m off its side.
    side = np.array([[2.0 + 1.1 + 1.5, 1.0, 0.5 + top - 0.3]])
    assert flat.clearance(side, 1.0)[0] == pytest.approx(1.5, abs=1e-9)
    # Margin and sigma: 0.5 m + 2 x 0.1 m of translation std (no rotation std), away from the pad.
    std = np.tile([0.1, 0.1, 0.1, 0.0, 0.0, 0.0], (times.size, 1))
    unsure = ThreatMap.from_forecast(times, cg, att, std, geo, margin_m=0.5, sigma_k=2.0, floor_z_m=-50.0)
    q = tm.body_to_world(np.array([2.5, 0.0, top + 1.0]), np.array([0.0]))
    assert unsure.clearance(q, 0.0)[0] == pytest.approx(1.0 - 0.5 - 0.2, abs=1e-9)


def test_edge_check_catches_an_obstacle_between_samples():
    # A thin pole at x = 5 between the first samples (0.91 m apart) of a 10 m edge.
    tm = ThreatMap.static(capsules=[(np.array([5.0, 0.0, -1.0]), np.array([5.0, 0.0, 1.0]), 0.05)])
    free, samples = tm.check_edges(np.zeros(3), 0.0, np.array([[10.0, 0.0, 0.0], [10.0, 3.0, 0.0]]), 0.0)
    assert samples.min(axis=1)[0] > 0.0  # the samples alone would call it free
    assert free.tolist() == [False, True]


# -- tree search -------------------------------------------------------------------------
def test_rrt_finds_a_collision_free_path_around_the_mast_in_space_time():
    threats, goal = _vessel()
    rrt = SpaceTimeRrtStar(DETERMINISTIC, LIMITS)
    res = rrt.solve(0.0, MAST_START, np.zeros(3), threats, goal, np.random.default_rng(3))
    assert res.solved and res.first_solution_iteration > 0
    t_goal = res.path[-1, 0]
    assert not threats.check_edges(MAST_START, 0.0, goal.at(np.array([t_goal])), t_goal)[0][0]
    assert _dense_min_clearance(threats, res.path) >= 0.0
    assert np.all(np.diff(res.path[:, 0]) > 0)
    assert np.linalg.norm(res.path[-1, 1:] - goal.at(res.path[-1:, 0])[0]) <= goal.radius_m


def test_every_tree_edge_respects_speed_and_acceleration_limits():
    threats, goal = _vessel()
    v0 = np.array([1.0, -0.5, 0.0])
    rrt = SpaceTimeRrtStar(DETERMINISTIC, LIMITS)
    tree = rrt.solve(0.0, MAST_START, v0, threats, goal, np.random.default_rng(5)).tree
    child = np.arange(1, tree.times.size)
    par = tree.parents[child]
    dur = tree.times[child] - tree.times[par]
    vel = (tree.positions[child] - tree.positions[par]) / dur[:, None]
    vmax, amax = LIMITS.max_speed_mps, LIMITS.max_accel_mps2
    assert np.all(dur > 0)
    assert np.all(np.linalg.norm(vel, axis=1) <= vmax + 1e-9)
    v_in = {0: (v0, math.inf)}
    for c, p, v, d in zip(child, par, vel, dur):
        v_in[int(c)] = (v, d)
    for c, p, v, d in zip(child, par, vel, dur):
        vp, dp = v_in[int(p)]
        window = 0.5 * d if p == 0 else min(d, dp)  # the blend rule of specfuse.plan.rrt
        assert np.linalg.norm(v - vp) <= amax * window + 1e-6
        if tree.is_goal[c]:
            vg = goal.velocity(np.array([tree.times[c]]))[0]
            assert np.linalg.norm(vg - v) <= 0.5 * amax * d + 1e-6


def test_rewiring_lowers_the_cost_on_a_fixed_seed():
    spheres = [(np.array([5.0, 5.0, 5.0]), 2.0), (np.array([3.0, 7.0, 4.0]), 1.2), (np.array([7.0, 3.0, 6.0]), 1.2)]
    tm = ThreatMap.static(spheres=spheres)
    goal = Goal.fixed([9.0, 9.0, 9.0], 0.1)
    bounds = (np.zeros(3), np.full(3, 10.0))
    costs = {}
    for rewire in (True, False):
        cfg = RrtConfig(space_time=False, weights=CostWeights(0.0, 1.0, 0.0), rewire=rewire, time_budget_s=math.inf,
                        max_iterations=300, improve_iterations=300, step_m=2.0)  # fmt: skip
        res = SpaceTimeRrtStar(cfg).solve(0.0, np.ones(3), np.zeros(3), tm, goal, np.random.default_rng(11), bounds=bounds)
        assert res.solved
        costs[rewire] = res.cost
    assert costs[True] < 0.97 * costs[False]


# -- smoothing ---------------------------------------------------------------------------
def test_smoothing_is_collision_free_feasible_and_cheaper_than_the_raw_path():
    threats, goal = _vessel()
    planner = Planner(PLANNER, np.random.default_rng(3))
    result = planner.plan(0.0, MAST_START, np.zeros(3), threats, goal)
    assert result.status == "planned"
    raw = planner.last_search.path
    traj = result.trajectory
    t = np.linspace(traj.t_start_s, traj.t_end_s, 2000)
    p, v, a = traj.kinematics(t)
    assert threats.clearance(p, t).min() >= 0.0
    assert np.abs(traj.roll_pitch(t)).max() <= math.radians(45.0)
    assert motor_thrust_n(a, LIMITS).max() <= 15.0
    assert np.abs(a).max() <= LIMITS.max_accel_mps2 + 1e-6
    w = planner.config.rrt.weights
    raw_cost = polyline_cost(raw[:, 0], raw[:, 1:], threats, w)
    smooth_cost = polyline_cost(t[::10], p[::10], threats, w)
    assert smooth_cost.length_m < raw_cost.length_m
    assert smooth_cost.total < raw_cost.total
    # It starts at the UAV's state and ends at the goal, moving with it.
    np.testing.assert_allclose(p[0], MAST_START, atol=1e-9)
    np.testing.assert_allclose(p[-1], goal.at(t[-1:])[0], atol=0.05)
    np.testing.assert_allclose(v[-1], goal.velocity(t[-1:])[0], atol=0.05)


def test_trajectory_samples_flat_attitude_with_the_given_yaw():
    traj = Trajectory(np.array([0.0, 1.0]), np.zeros((2, 3)), np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0]]),
                      np.array([[1.0, 0.5, 0.0], [1.0, 0.5, 0.0]]), np.zeros((1, 3)), yaw_rad=0.7)  # fmt: skip
    p, v, a, q = traj.sample(0.5)
    assert p.shape == (3,) and q.shape == (4,)
    np.testing.assert_allclose(a, [1.0, 0.5, 0.0])
    w, x, y, z = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # fmt: skip
    thrust = a + [0.0, 0.0, 9.80665]
    np.testing.assert_allclose(r[:, 2], thrust / np.linalg.norm(thrust), atol=1e-12)
    heading = np.array([math.cos(0.7), math.sin(0.7), 0.0])
    assert r[:, 1] @ heading == pytest.approx(0.0, abs=1e-12)  # body x in the plane of heading and thrust
    assert r[:, 0] @ heading > 0.9
    batch = traj.sample(np.array([0.0, 0.5, 2.0]))
    assert batch.position.shape == (3, 3) and batch.quaternion.shape == (3, 4)
    np.testing.assert_allclose(np.linalg.norm(batch.quaternion, axis=1), 1.0)
    np.testing.assert_allclose(batch.acceleration[2], 0.0)  # after the end: coasting


# -- planner -----------------------------------------------------------------------------
def test_replan_warm_start_needs_fewer_iterations_than_a_cold_plan():
    threats, goal = _vessel()
    cfg = PLANNER
    planner = Planner(cfg, np.random.default_rng(3))
    cold = planner.plan(0.0, MAST_START, np.zeros(3), threats, goal)
    assert cold.status == "planned"
    t1 = 0.3
    p, v, a = cold.trajectory.kinematics(t1)
    threats2, goal2 = _vessel(t1, phase=0.2)
    warm = planner.replan(t1, p, v, threats2, goal2, acceleration=a, force=True)
    assert warm.status == "replanned"
    assert warm.iterations < cold.iterations
    assert planner.last_search.first_solution_iteration <= cfg.max_seeds + 1  # the seeds (and the old end)
    assert check_trajectory(warm.trajectory, threats2, LIMITS).ok
    cold_again = Planner(cfg, np.random.default_rng(3)).plan(t1, p, v, threats2, goal2, acceleration=a)
    assert warm.iterations < cold_again.iterations


def test_a_start_acceleration_beyond_the_plan_box_still_gives_a_verified_plan():
    # The controller's box is wider than the plan's (4 against 3 m/s^2): its last command must not
    # leave the smoother with a start state that no time allocation can verify.
    threats, goal = _vessel()
    over = np.array([4.0, -3.5, 0.0])
    result = Planner(PLANNER, np.random.default_rng(3)).plan(0.0, MAST_START, np.zeros(3), threats, goal,
                                                             acceleration=over)  # fmt: skip
    assert result.status == "planned"
    traj = result.trajectory
    assert check_trajectory(traj, threats, LIMITS).ok
    _, _, a0 = traj.kinematics(np.array([traj.t_start_s]))
    np.testing.assert_allclose(a0[0], [3.0, -3.0, 0.0], atol=1e-9)  # the nearest acceleration in the box


def test_replan_keeps_the_plan_while_the_forecast_holds_still():
    threats, goal = _vessel()
    planner = Planner(PLANNER, np.random.default_rng(1))
    first = planner.plan(0.0, np.array([-12.0, 4.0, 6.0]), np.zeros(3), threats, goal)
    assert first.status == "planned"
    for t in (0.05, 0.4):  # before the replan period, and after it with an unchanged forecast
        p, v, _ = first.trajectory.kinematics(t)
        kept = planner.replan(t, p, v, threats, goal)
        assert kept.status == "kept" and kept.trajectory is first.trajectory and not kept.searched
    moved, moved_goal = _vessel(0.0, phase=1.0)
    p, v, _ = first.trajectory.kinematics(0.4)
    again = planner.replan(0.4, p, v, moved, moved_goal)
    assert again.status == "replanned" and again.searched


def test_a_plan_that_no_longer_verifies_is_replaced_at_once_within_the_replan_period():
    threats, goal = _vessel()
    planner = Planner(PLANNER, np.random.default_rng(1))
    first = planner.plan(0.0, np.array([-12.0, 4.0, 6.0]), np.zeros(3), threats, goal)
    t_mid = 0.5 * (first.trajectory.t_start_s + first.trajectory.t_end_s)
    ball = first.trajectory.kinematics(np.array([t_mid]))[0][0]
    blocked = ThreatMap.static(spheres=[(ball, 0.8)])  # a new threat across the current plan, nothing else moved
    p, v, _ = first.trajectory.kinematics(0.05)
    result = planner.replan(0.05, p, v, blocked, goal)  # well inside the 0.2 s replan period
    assert result.status == "replanned" and result.reason == "current plan no longer verifies"
    times = np.linspace(0.05, result.trajectory.t_end_s, 400)
    assert float(blocked.clearance(result.trajectory.kinematics(times)[0], times).min()) >= 0.0


def test_planner_falls_back_to_kept_or_hold_when_the_goal_is_unreachable():
    threats, goal = _vessel()
    cfg = PlannerConfig(rrt=RrtConfig(time_budget_s=math.inf, max_iterations=60), time_budget_s=math.inf,
                        replan_search_budget_s=math.inf)  # fmt: skip
    mast_top = lambda t: threats.body_to_world(np.array([0.3, 0.0, 1.5]), t)  # noqa: E731 - inside the mast
    blocked = Goal(mast_top, 0.3, 1.0, 18.0)
    start, v0 = np.array([-12.0, 4.0, 6.0]), np.array([1.0, 0.0, 0.0])
    fresh = Planner(cfg, np.random.default_rng(2)).plan(0.0, start, v0, threats, blocked)
    assert fresh.status == "hold" and math.isinf(fresh.cost)
    p, v, _ = fresh.trajectory.kinematics(np.array([0.0, 5.0]))
    np.testing.assert_allclose(p[0], start) and np.testing.assert_allclose(v[1], 0.0, atol=1e-9)
    planner = Planner(cfg, np.random.default_rng(2))
    good = planner.plan(0.0, start, v0, threats, goal)
    assert good.status == "planned"
    too_soon = Goal(goal.position, 0.3, 0.5, 0.6)  # 18 m away within 0.6 s: beyond any admissible edge
    for unreachable in (blocked, too_soon):
        p, v, _ = good.trajectory.kinematics(0.3)
        kept = planner.replan(0.3, p, v, threats, unreachable, force=True)
        assert kept.status == "kept" and kept.trajectory is good.trajectory
    # Far off the last plan, keeping it is no longer a reference the UAV is on: hold.
    p, v, _ = good.trajectory.kinematics(0.3)
    off = planner.replan(0.3, p + [0.0, 3.0, 0.0], v, threats, blocked, force=True)
    assert off.status == "hold" and off.trajectory is not good.trajectory


def test_same_seed_same_path():
    threats, goal = _vessel()
    cfg = PLANNER
    runs = []
    for _ in range(2):
        planner = Planner(cfg, np.random.default_rng(42))
        result = planner.plan(0.0, MAST_START, np.zeros(3), threats, goal)
        runs.append((planner.last_search.path, result.trajectory.position))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    other = Planner(cfg, np.random.default_rng(43))
    other.plan(0.0, MAST_START, np.zeros(3), threats, goal)
    assert not np.array_equal(other.last_search.path, runs[0][0])
