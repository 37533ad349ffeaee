"""The landing guidance's touchdown rules on hand-made pad outlooks."""

import math
from dataclasses import replace

import numpy as np
import pytest

from specfuse.control.guidance import Guidance, GuidanceConfig, PadOutlook
from specfuse.control.supervisor import Phase
from specfuse.core.conventions import GRAVITY_MPS2

GEAR = 0.12
M = 40


def outlook(normal_tilt_rad: float = 0.0, accel_x: float = 0.0) -> PadOutlook:
    """A still pad at the origin, its deck normal tilted about y by ``normal_tilt_rad`` (toward +x)."""
    t = np.arange(M) * 0.05
    zeros = np.zeros((M, 3))
    normal = np.tile([math.sin(normal_tilt_rad), 0.0, math.cos(normal_tilt_rad)], (M, 1))
    accel = zeros.copy()
    accel[:, 0] = accel_x
    return PadOutlook(t, zeros, zeros, accel, zeros, normal, np.full(M, abs(normal_tilt_rad)), np.full((M, 3), 0.01),
                      0.0, 0.95)  # fmt: skip


def test_mismatch_is_against_the_lean_the_wind_and_the_pad_demand():
    g = Guidance(GuidanceConfig(), GEAR)
    lean = math.radians(12.0)
    wind = np.array([-GRAVITY_MPS2 * math.tan(lean), 0.0, 0.0])  # pushes toward -x: the UAV leans toward +x
    np.testing.assert_allclose(g.mismatch_rad(outlook(lean), wind), 0.0, atol=1e-9)
    np.testing.assert_allclose(g.mismatch_rad(outlook(-lean), wind), 2 * lean, atol=1e-9)
    # A pad accelerating toward +x needs the same lean with no wind.
    np.testing.assert_allclose(g.mismatch_rad(outlook(lean, accel_x=GRAVITY_MPS2 * math.tan(lean)), np.zeros(3)), 0.0,
                               atol=1e-9)  # fmt: skip
    square, crossed = outlook(lean), outlook(-lean)
    assert g.calm_window(square, g.mismatch_rad(square, wind)) and not g.calm_window(crossed, g.mismatch_rad(crossed, wind))


def test_the_thrust_cone_acts_on_the_uavs_own_clearance_and_a_hold_off_climbs_at_full_speed():
    c = GuidanceConfig()
    g = Guidance(c, GEAR)
    pad = outlook()
    g.start(np.array([0.0, 0.0, c.final_height_m]), pad)
    assert g.reference(Phase.TOUCHDOWN, pad, 30, clearance_m=0.3).thrust_axis_limit is None
    limit = g.reference(Phase.TOUCHDOWN, pad, 30, clearance_m=0.0).thrust_axis_limit
    assert limit is not None and limit[1] == pytest.approx(c.align_angle_rad)
    later = outlook()
    for k in range(1, 40):  # 2 s of committed descent lower the reference below the deck
        g.reference(Phase.TOUCHDOWN, replace(later, times_s=later.times_s + 0.05 * k), 30)
    height = g.reference(Phase.DESCEND, replace(later, times_s=later.times_s + 2.0), 30).state
    rise = height[1:, 2] - height[:-1, 2]
    assert rise[0] == pytest.approx(c.climb_speed_mps * 0.05, rel=1e-6)  # not the 0.5 m/s of the descent


def test_on_a_tilted_deck_the_cg_is_aimed_so_its_foot_along_the_normal_meets_the_pad():
    """Success is judged by the CG's foot along the deck normal, and at contact the CG sits the gear
    height from the deck along it: once the heave blend is complete the reference puts the CG at
    ``gear n`` from the pad horizontally (toward the deck's downhill side), the supervisor's error is
    measured from there, and on a level deck, or high above it in ``track``, there is no shift."""
    c = GuidanceConfig()
    tilt = math.radians(8.0)
    for phase, tilted, expected in ((Phase.DESCEND, True, GEAR * math.sin(tilt)), (Phase.DESCEND, False, 0.0),
                                    (Phase.TRACK, True, 0.0)):  # fmt: skip
        g = Guidance(c, GEAR)
        pad = outlook(tilt if tilted else 0.0)
        g.start(np.array([0.0, 0.0, c.final_height_m]), pad)
        for k in range(1, 61):  # 3 s: the blend (1.5 s) completes
            ref = g.reference(phase, replace(pad, times_s=pad.times_s + 0.05 * k), 30)
        np.testing.assert_allclose(ref.state[:, 0], expected, atol=1e-12)
        np.testing.assert_allclose(ref.state[:, 1], 0.0, atol=1e-12)
        np.testing.assert_allclose(g.aim_offset_xy(pad), [expected, 0.0], atol=1e-12)


def test_a_staged_descent_stops_at_the_stage_height_and_its_lowering_time_is_what_remains():
    c = GuidanceConfig()
    g = Guidance(c, GEAR)
    pad = outlook()
    g.start(np.array([0.0, 0.0, 2.0]), pad)
    for k in range(1, 120):  # 6 s: long enough to reach either height from 2 m at 0.5 m/s
        ref = g.reference(Phase.DESCEND, replace(pad, times_s=pad.times_s + 0.05 * k), 30, stage=True)
    assert ref.state[0, 2] == pytest.approx(c.stage_height_m)
    assert g.lowering_time_s() == pytest.approx((c.stage_height_m - c.final_height_m) / c.descent_speed_mps)
    for k in range(120, 200):
        ref = g.reference(Phase.DESCEND, replace(pad, times_s=pad.times_s + 0.05 * k), 30)
    assert ref.state[0, 2] == pytest.approx(c.final_height_m) and g.lowering_time_s() == 0.0


def test_a_ditch_from_near_the_deck_climbs_to_the_hold_height_before_it_flies_clear():
    guidance = Guidance(GuidanceConfig(), GEAR)
    pad = replace(outlook(), heave_std_m=0.77)  # sea state 5: the hold height clears four heave sigmas
    hold = guidance.hold_height(pad)
    start = np.array([0.2, 0.0, 0.5])  # the final height of a descent
    guidance.ditch(start, pad)
    path = guidance.reference(Phase.DITCH, pad, M - 1).state[:, :3]
    below = path[:, 2] < hold - 1e-9
    assert hold > 3.0 and below[0] and not below[-1]
    np.testing.assert_allclose(path[below, :2], np.tile(start[:2], (below.sum(), 1)))  # straight up first
    assert np.all(np.diff(path[below, 2]) > 0) and path[-1, 0] > start[0] + 0.2  # then level, away from the pad
    high = Guidance(GuidanceConfig(), GEAR)
    high.ditch(np.array([0.2, 0.0, hold + 1.0]), pad)  # already above it: level at once
    level = high.reference(Phase.DITCH, pad, M - 1).state[:, :3]
    assert np.allclose(level[:, 2], hold + 1.0) and level[-1, 0] > 2.0
