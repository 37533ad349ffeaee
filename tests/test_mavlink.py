"""The MAVLink bridge: the NED/FRD edge, a link that counts what it drops, bad connections as one line, and whole
flights over loopback against a simulated PX4 vehicle that plays the project's own plant and deck."""

import json
import math
import multiprocessing
import socket
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pymavlink", reason="the mavlink extra (pymavlink) is not installed")

from specfuse.bridge import edge  # noqa: E402
from specfuse.bridge.bridge import expected_mode  # noqa: E402
from specfuse.bridge.link import Link, open_link  # noqa: E402
from specfuse.core.conventions import GRAVITY_MPS2  # noqa: E402
from specfuse.core.frames import heading_swap, quat_swap  # noqa: E402
from specfuse.core.geometry import euler_to_matrix, matrix_to_euler, matrix_to_quat, quat_to_matrix  # noqa: E402
from specfuse.core.messages import TagSample  # noqa: E402

WARMUP_S = 60.0
PATIENCE_S = 600.0
"""Wall-clock guards of the loopback flights against a peer that never answers, not a pace: each side waits for the
other's messages (the bridge for the vehicle's first HEARTBEAT, the vehicle for the bridge's), so a loaded machine
makes a flight slower, never different."""
SETPOINT_WAIT_S = 60.0
"""How long the vehicle waits for each cycle's setpoint (lock-step): far over any cycle of a loaded machine."""


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "specfuse.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_frames_ned_frd_against_known_attitudes():
    level_north_enu = matrix_to_quat(euler_to_matrix(0.0, 0.0, math.pi / 2))  # nose north, in ENU/FLU
    assert np.allclose(quat_swap(level_north_enu), [1.0, 0.0, 0.0, 0.0], atol=1e-12)  # identity in NED/FRD
    tilted = matrix_to_quat(euler_to_matrix(0.2, 0.1, math.pi / 2))  # right wing down, nose down (FLU signs)
    roll, pitch, yaw = matrix_to_euler(quat_to_matrix(quat_swap(tilted)))
    assert (roll, pitch, yaw) == (pytest.approx(0.2), pytest.approx(-0.1), pytest.approx(0.0, abs=1e-12))  # FRD: nose up is +
    assert heading_swap(0.0) == pytest.approx(math.pi / 2) and heading_swap(math.pi / 2) == pytest.approx(0.0)


class _Msg:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def test_edge_round_trips_and_signs():
    q = matrix_to_quat(euler_to_matrix(0.1, -0.05, 2.0))
    att = _Msg(**edge.encode_attitude(12.0, q, np.zeros(3)))
    assert np.allclose(edge.decode_attitude(att), q, atol=1e-12)
    at_rest = _Msg(**edge.encode_imu(12.0, [0.0, 0.0, GRAVITY_MPS2], [0.1, 0.0, 0.0]))
    assert at_rest.zacc == pytest.approx(-GRAVITY_MPS2)  # FRD: an accelerometer at rest reads -g on z
    imu = edge.decode_imu(at_rest, q)
    assert np.allclose(imu.accel_body_mps2, [0.0, 0.0, GRAVITY_MPS2]) and imu.t_s == pytest.approx(12.0)
    fix = _Msg(**edge.encode_gnss(3.5, [10.0, 20.0, 5.0], [1.0, 0.0, -0.5]))
    assert (fix.x, fix.y, fix.z) == (20.0, 10.0, -5.0)  # north, east, down
    decoded = edge.decode_gnss(fix)
    assert np.allclose(decoded.position_m, [10.0, 20.0, 5.0]) and decoded.t_measured_s == pytest.approx(3.5)
    tag = edge.decode_tag(_Msg(**edge.encode_tag(TagSample(4.0, np.array([0.3, -0.2, -3.0]), 3.02))))
    assert np.allclose(tag.tag_in_camera_m, [0.3, -0.2, -3.0])
    assert edge.decode_tag(_Msg(**{**edge.encode_tag(TagSample(4.0, np.ones(3), 1.7)), "position_valid": 0})) is None
    battery = _Msg(**edge.encode_battery(24.123))
    assert edge.decode_battery_v(battery) == pytest.approx(24.123)
    sp = _Msg(**edge.encode_setpoint(9.0, [1.0, 2.0, 3.0], [0.5, 0.0, 0.0], [0.0, 0.0, 1.0], math.pi / 2, 1, 1))
    assert (sp.x, sp.y, sp.z, sp.afz, sp.yaw) == (2.0, 1.0, -3.0, -1.0, pytest.approx(0.0))
    assert sp.type_mask == edge.POSITION_VELOCITY_ACCEL_YAW


def test_expected_modes_of_px4_and_ardupilot():
    armed = 128 | 1
    assert expected_mode(_Msg(autopilot=12, base_mode=armed, custom_mode=6 << 16)) == ("px4", True)  # OFFBOARD
    assert expected_mode(_Msg(autopilot=12, base_mode=armed, custom_mode=3 << 16)) == ("px4", False)  # POSCTL
    assert expected_mode(_Msg(autopilot=12, base_mode=1, custom_mode=6 << 16)) == ("px4", False)  # disarmed
    assert expected_mode(_Msg(autopilot=3, base_mode=armed, custom_mode=4)) == ("ardupilot", True)  # GUIDED
    assert expected_mode(_Msg(autopilot=3, base_mode=armed, custom_mode=5)) == ("ardupilot", False)  # LOITER
    assert expected_mode(_Msg(autopilot=8, base_mode=armed, custom_mode=0)) == (None, False)


def test_the_link_counts_malformed_foreign_and_out_of_order_and_never_raises():
    port = _free_port()
    link = Link(open_link(f"udp:127.0.0.1:{port}", "--connect"), "test", bind_on_heartbeat=True)
    sender = open_link(f"udpout:127.0.0.1:{port}", "vehicle", source_system=1, source_component=1)
    foreign = open_link(f"udpout:127.0.0.1:{port}", "other", source_system=9, source_component=1)
    rng = np.random.default_rng(7)
    try:
        sender.mav.highres_imu_send(**edge.encode_imu(1.0, np.zeros(3), np.zeros(3)))  # before any HEARTBEAT
        sender.mav.heartbeat_send(2, 12, 129, 6 << 16, 4)
        for k in range(5):
            sender.write(rng.integers(0, 256, 40, dtype=np.uint8).tobytes().replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00"))
            frame = bytearray(sender.mav.highres_imu_encode(**edge.encode_imu(2.0 + k, np.zeros(3), np.zeros(3))).pack(sender.mav))
            frame[-2] ^= 0x5A  # checksum broken
            sender.write(bytes(frame))
            foreign.mav.highres_imu_send(**edge.encode_imu(2.0 + k, np.zeros(3), np.zeros(3)))
            sender.mav.highres_imu_send(**edge.encode_imu(2.0 + k, np.zeros(3), np.zeros(3)))
            sender.mav.highres_imu_send(**edge.encode_imu(1.5 + k, np.zeros(3), np.zeros(3)))  # older: out of order
        got, deadline = [], time.monotonic() + 30.0  # loopback delivers at once; the deadline only guards a hang
        while len(got) < 6 or link.counts["foreign"] < 6 or link.counts["out_of_order"] < 5:
            assert time.monotonic() < deadline, (got, link.counts)
            got += link.poll()
            time.sleep(0.01)
    finally:
        for c in (sender, foreign):
            c.close()
        link.close()
    kinds = [m.get_type() for m in got]
    assert kinds == ["HEARTBEAT"] + ["HIGHRES_IMU"] * 5
    assert [m.time_usec for m in got[1:]] == [int((2.0 + k) * 1e6) for k in range(5)]
    assert link.counts["foreign"] == 6  # the five of system 9 and the message before the vehicle's HEARTBEAT
    assert link.counts["out_of_order"] == 5
    assert link.counts["malformed"] >= 5  # at least the five broken checksums (junk may be split into more)


def test_bad_connections_are_one_line_with_exit_code_2(capsys):
    port = _free_port()
    cases = [
        (("--connect", "udp:127.0.0.1", "--deck", f"udp:127.0.0.1:{port}"), "--connect 'udp:127.0.0.1' is not a connection"),
        (("--connect", "/dev/ttyNOPE", "--deck", f"udp:127.0.0.1:{port}"), "is not a connection: use udp:HOST:PORT"),
        (("--connect", f"udp:127.0.0.1:{port}", "--deck", "udp:127.0.0.1:70000"), "--deck 'udp:127.0.0.1:70000' is not a connection"),
        (("--connect", "udp:203.0.113.1:14550", "--deck", f"udp:127.0.0.1:{port}"), "--connect 'udp:203.0.113.1:14550': "),
        (("--connect", f"udp:127.0.0.1:{port}", "--deck", f"udp:127.0.0.1:{port}", "--connect-timeout", "0"),
         "--connect-timeout 0 s must be within (0, 3600] s"),
        (("--connect", f"udp:127.0.0.1:{port}", "--deck", f"udp:127.0.0.1:{port}", "--state-timeout", "-1"),
         "--state-timeout -1 s must be within (0, 60] s"),
        (("--connect", f"udp:127.0.0.1:{port}", "--deck", f"udp:127.0.0.1:{_free_port()}", "--connect-timeout", "1"),
         f"no HEARTBEAT from a vehicle on udp:127.0.0.1:{port} within 1 s"),
    ]
    from specfuse import cli

    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # a port another program listens on
    busy.bind(("127.0.0.1", 0))
    cases.append((("--connect", f"udp:127.0.0.1:{busy.getsockname()[1]}", "--deck", f"udp:127.0.0.1:{port}"),
                  "Address already in use"))  # fmt: skip
    for args, message in cases:  # in this process: the CLI's own entry point, without an interpreter's start each
        code = cli.main(["fly", *args])
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, (args, err)
    busy.close()
    result = _cli("fly", *cases[0][0])  # and once as a process, exit code and all
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and cases[0][1] in result.stderr, result.stderr


def _bridge(pv: int, pd: int, max_time: float, *timeouts: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "specfuse.cli", "fly", "--connect", f"udp:127.0.0.1:{pv}", "--deck",
                             f"udp:127.0.0.1:{pd}", "--max-time", str(max_time), "--json",
                             "--connect-timeout", str(PATIENCE_S), *timeouts],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


def _config(max_time: float):
    from specfuse.cli import _trial_config

    return replace(_trial_config("paper-sim", None, 1, max_time, 0.0, 1.0, 0.0, 0.0), warmup_s=WARMUP_S)


def _fly(max_time: float, faults, autopilot: str = "px4", timeouts: tuple[str, ...] = ()):
    """The bridge as a process and the simulated vehicle here; the vehicle resends its HEARTBEAT until the bridge,
    once its sockets are bound and its stack built, answers with its own (no fixed wait for the bridge to start)."""
    from specfuse.sim.mavlink_vehicle import run_mavlink_trial

    pv, pd = _free_port(), _free_port()
    bridge = _bridge(pv, pd, max_time, *timeouts)
    try:
        result, log = run_mavlink_trial(_config(max_time), f"udpout:127.0.0.1:{pv}", f"udpout:127.0.0.1:{pd}",
                                        faults=faults, autopilot=autopilot, setpoint_wait_s=SETPOINT_WAIT_S)  # fmt: skip
        out, err = bridge.communicate(timeout=PATIENCE_S)
    finally:
        if bridge.poll() is None:
            bridge.kill()
    return result, log, bridge.returncode, json.loads(out) if out.strip() else None, err


@pytest.mark.slow
def test_a_landing_over_mavlink_loopback_matches_the_in_process_trial():
    """Tolerances: the same outcome, both inside the envelope, deviations within 10 cm of each other; the first two
    phase changes within 0.1 s and the first commit to touchdown within 3 s of the in-process trial's (measured: 0.4
    and 1.6 s early in two runs). The autopilot
    flies the acceleration setpoint with its own disturbance observer and the links carry single-precision floats,
    so the flights part slowly: a hold-off decided on millimetres (3.5 cm) can move the touchdown to a later calm
    window, so the landing time itself is not compared."""
    from specfuse.sim.mavlink_vehicle import LinkFaults
    from specfuse.sim.trial import run_trial

    # The in-process trial flies in its own process meanwhile: the loopback pair runs in lock-step, one side waiting
    # for the other, so the two together leave a core for it.
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        reference_future = pool.submit(run_trial, _config(120.0))
        # Link health is not under test here: timeouts long enough that a stall of a loaded machine is not a lost link.
        result, log, code, report, err = _fly(120.0, LinkFaults(bad_every=50, seed=3),
                                              timeouts=("--heartbeat-timeout", "30", "--state-timeout", "30"))
        reference = reference_future.result(timeout=PATIENCE_S).to_dict()
    flown = result.to_dict()
    assert code == 0 and report["outcome"] == "landed", err
    assert report["autopilot"] == "px4" and report["t_start_s"] == result.t_start_s  # not before it was armed in OFFBOARD
    assert report["cycles"] == report["setpoints"] and report["deck_samples"] == log.deck_sent  # none lost
    assert flown["outcome"] == reference["outcome"] == "landed"
    assert abs(flown["landing_deviation_cm"] - reference["landing_deviation_cm"]) <= 10.0
    first_touchdown = [next(e["t_s"] for e in r["failsafe_events"] if e["to"] == "touchdown") for r in (flown, reference)]
    assert abs(first_touchdown[0] - first_touchdown[1]) <= 3.0
    assert flown["success"] and reference["success"]
    # every phase change went out as STATUSTEXT and came back as the same events
    assert [(e["from"], e["to"]) for e in flown["failsafe_events"]] == [(e["from"], e["to"]) for e in report["events"]]
    for ours, theirs in zip(report["events"][:2], reference["failsafe_events"][:2]):
        assert ours["to"] == theirs["to"] and abs(ours["t_s"] - theirs["t_s"]) <= 0.1
    # the bad frames were counted and dropped, the flight went on
    vehicle = report["vehicle_link"]
    assert vehicle["foreign"] == log.injected["foreign"] and vehicle["out_of_order"] >= log.injected["out_of_order"] > 0
    assert vehicle["malformed"] >= log.injected["malformed"] > 0


@pytest.mark.slow
def test_a_link_cut_mid_approach_holds_then_leaves_the_vehicle_to_its_failsafe():
    from specfuse.sim.mavlink_vehicle import LinkFaults

    result, log, code, report, err = _fly(14.0, LinkFaults(cut_after_s=2.0), autopilot="ardupilot")
    assert code == 3 and report["outcome"] == "link_lost", err
    assert report["autopilot"] == "ardupilot" and report["t_start_s"] == result.t_start_s  # waited for GUIDED
    assert report["holds"] > 0
    cut_t = result.t_start_s + 2.0
    holds = [(t, p, v) for t, p, v in log.setpoints if t >= cut_t - 0.05 and np.allclose(v, 0.0)]
    assert holds, "no hold setpoint reached the vehicle"
    assert np.linalg.norm(holds[-1][1] - log.cut_position_m) < 0.5  # held where the stack last saw itself
    assert log.failsafe_t_s is not None and log.failsafe_t_s > cut_t  # then the autopilot's own failsafe
    assert result.outcome.value != "crash"
    assert np.linalg.norm(result.log.uav_m[-1] - log.cut_position_m) < 1.5
