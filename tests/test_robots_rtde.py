"""The UR RTDE adapter and peer: against the ur-rtde client library, against each other, and
against hostile or broken servers. Everything runs on 127.0.0.1.
"""

import json
import math
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pegtube as pt
from fakes import ScriptedRobot
from pegtube.control import InsertionConfig, InsertionController
from pegtube.robots import GuardLimits, RtdeConfig, RtdeError, RtdeRobot, urscript
from pegtube.robots.ur_rtde import (
    DATA_PACKAGE,
    GET_URCONTROL_VERSION,
    REQUEST_PROTOCOL_VERSION,
    SETUP_INPUTS,
    SETUP_OUTPUTS,
    START,
    PackageReader,
    pack,
    rot_from_rotvec,
    rotvec_from_rot,
    text_message,
)
from pegtube.sim import CellConfig, SimCell
from pegtube.sim.peers import RtdeControllerEmulator

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
PEERS = Path(__file__).parent / "peers"

#: a test against the emulator on its own clock, which stands in for a controller with a CPU of its
#: own: on the real-time worker (one such test at a time) and at real-time priority. Beside the other
#: worker's wall-clock episode on CI, the emulator's thread at normal priority streamed every
#: 10.2 ms for 8 ms requested, and the link refused it at connect.
wall_clock = pytest.mark.usefixtures("realtime_harness")
one_at_a_time = pytest.mark.xdist_group("realtime")


def test_rotvec_round_trip_including_half_turns():
    rng = np.random.default_rng(1)
    for _ in range(300):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        ang = rng.choice([rng.uniform(0, math.pi), math.pi - rng.uniform(0, 1e-8), 0.0])
        R = rot_from_rotvec(axis * ang)
        np.testing.assert_allclose(rot_from_rotvec(rotvec_from_rot(R)), R, atol=1e-7)


# ur-rtde connects to 30004 only: both cases on one worker, one after the other (at -n 3 they
# once ran at once and the second found the port taken)
@pytest.mark.xdist_group("rtde-port-30004")
@pytest.mark.parametrize("order", [["timestamp", "actual_TCP_pose", "actual_TCP_force"],
                                   ["actual_TCP_force", "timestamp", "actual_TCP_pose"]])
def test_ur_rtde_reads_exactly_what_the_peer_sent_in_any_variable_order(order):
    robot = ScriptedRobot(period_s=0.008)
    try:
        peer = RtdeControllerEmulator(robot, vertical_rotvec=(0.0, 0.0, 0.0), port=30004).start()
    except OSError as exc:
        pytest.fail(f"127.0.0.1:30004 (the only port ur-rtde connects to) is taken: {exc}")
    try:
        proc = subprocess.run([sys.executable, str(PEERS / "urrtde_receive.py"), "127.0.0.1", "125",
                               ",".join(order)], capture_output=True, text=True, timeout=60)
    finally:
        peer.stop()
    assert proc.returncode == 0, proc.stderr
    samples = json.loads(proc.stdout.strip().splitlines()[-1])["samples"]
    assert len(samples) >= 10 and peer.error is None
    for s in samples:
        t = s["timestamp"]
        p, w = ScriptedRobot.pose_at(t), ScriptedRobot.wrench_at(t)
        assert s["pose"][:3] == pytest.approx([p.x_mm / 1e3, p.y_mm / 1e3, p.z_mm / 1e3], abs=1e-12)
        assert s["pose"][3:] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
        assert s["force"] == pytest.approx([*w.force_n, *w.torque_nm], abs=1e-12)
    ts = [s["timestamp"] for s in samples]
    assert ts == sorted(ts) and len(set(ts)) > 5  # a live stream, not one repeated package


@wall_clock
@one_at_a_time
def test_peer_streams_on_its_own_clock_at_the_requested_frequency():
    peer = RtdeControllerEmulator(ScriptedRobot(0.002)).start()
    s = socket.create_connection(peer.address, timeout=2)
    reader = PackageReader(s)
    try:
        def req(t, body=b""):
            s.sendall(pack(t, body))
            return reader.next(time.monotonic() + 2)

        assert req(REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2))[1] == b"\x01"
        out = req(SETUP_OUTPUTS, struct.pack(">d", 250.0) + b"timestamp,")
        assert out[1] == b"\x01DOUBLE"  # the trailing comma names no fourth variable
        req(START)
        t0, n = time.monotonic(), 0
        while time.monotonic() - t0 < 1.0:  # no inputs at all: it streams anyway
            got = reader.next(time.monotonic() + 1)
            n += got is not None and got[0] == DATA_PACKAGE
    finally:
        s.close()
        peer.stop()
    assert 200 <= n <= 300


def _episode_peer(**kw):
    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), CellConfig(), seed=5)
    return cell, RtdeControllerEmulator(cell, lockstep=True, **kw).start()


def _cfg(peer, **kw):
    base = dict(host="127.0.0.1", port=peer.address[1], frequency_hz=1 / 0.012, timeout_s=2.0,
                limits=GuardLimits(max_step_mm=1.0), connect_timeout_s=5.0)
    base.update(kw)
    return RtdeConfig(**base)


#: limits that let a scripted robot (which does not follow) run: only the link's reading is tested
LOOSE = GuardLimits(track_tol_mm=1e4, workspace_mm=1e4, max_step_mm=1e3, max_speed_mm_s=1e4)


@wall_clock
@one_at_a_time
def test_full_episode_through_rtde():
    cell, peer = _episode_peer()
    try:
        with RtdeRobot(_cfg(peer)).connect() as robot:
            assert robot.read_pose().z_mm == pytest.approx(cell.read_pose().z_mm, abs=1e-6)
            assert robot.stats.controller_version[0] == 5
            res = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        peer.stop()
    assert peer.error is None and peer.packages > 500
    assert res.success, res.outcome
    final = cell.true_tcp_mm()
    assert math.hypot(final[0], final[1]) < TUBE.inner_radius_mm - PEG.radius_mm + 0.05


@wall_clock
@one_at_a_time
def test_the_adapter_reads_the_newest_package_when_its_loop_is_slow():
    robot = ScriptedRobot(period_s=0.008)
    peer = RtdeControllerEmulator(robot, vertical_rotvec=(0, 0, 0)).start()
    try:
        with RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=125.0,
                                  require_program=False, limits=LOOSE)).connect() as r:
            lags = []
            for _ in range(40):
                time.sleep(0.03)  # a 30 ms loop against a 125 Hz stream
                r.cycle()
                lags.append(robot.t - (r.time_s() + r._t0))
    finally:
        peer.stop()
    assert max(lags[5:]) < 3 * 0.008  # never more than a couple of packages behind (was 1.76 s)
    assert r.stats.skipped > 100


def test_cb3_refuses_500_hz_and_a_silent_server_times_out():
    peer = RtdeControllerEmulator(ScriptedRobot(0.002), version=(3, 15, 7, 0)).start()
    try:
        with pytest.raises(RtdeError, match=r"CB3.*at most 125 Hz"):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=500.0)).connect()
    finally:
        peer.stop()
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    t0 = time.monotonic()
    try:
        with pytest.raises(RtdeError, match="no reply from the controller in time"):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=srv.getsockname()[1], timeout_s=0.3,
                                 connect_timeout_s=0.5)).connect()
    finally:
        srv.close()
    assert time.monotonic() - t0 < 2.0


def _hostile_server(script):
    """A server that answers the handshake via ``script(conn, reader)`` in a thread."""
    from pegtube.control.warmup import prepare_process

    # the link warms the process up once, at its first connect (seconds on a busy host: 16 s once
    # beside two CPU hogs); the tests' deadlines are the link's
    prepare_process()
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(5)

    def run():
        try:
            conn, _ = srv.accept()
        except OSError:
            return
        conn.settimeout(5)
        try:
            script(conn, PackageReader(conn))
        except Exception:
            pass
        finally:
            conn.close()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return srv, th


def _handshake(conn, reader, data=b""):
    for _ in range(5):
        t, _ = reader.next(time.monotonic() + 5)
        if t == REQUEST_PROTOCOL_VERSION:
            conn.sendall(pack(t, b"\x01"))
        elif t == GET_URCONTROL_VERSION:
            conn.sendall(pack(t, struct.pack(">IIII", 5, 15, 0, 1)))
        elif t == SETUP_OUTPUTS:
            conn.sendall(pack(t, b"\x01DOUBLE,VECTOR6D,UINT32,INT32,VECTOR6D"))
        elif t == SETUP_INPUTS:
            conn.sendall(pack(t, b"\x02" + b",".join([b"DOUBLE"] * 6 + [b"INT32"])))
        elif t == START:
            conn.sendall(pack(t, b"\x01"))
            return


def test_a_server_flooding_text_messages_cannot_hang_the_adapter():
    def flood(conn, reader):
        end = time.monotonic() + 4
        while time.monotonic() < end:
            conn.sendall(text_message("hello", 3) * 50)

    srv, _ = _hostile_server(flood)
    t0 = time.monotonic()
    try:
        with pytest.raises(RtdeError, match="in time"):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=srv.getsockname()[1], timeout_s=0.3,
                                 connect_timeout_s=1.0)).connect()
    finally:
        srv.close()
    assert time.monotonic() - t0 < 2.5


@pytest.mark.parametrize("payload,needle", [
    (b"\x01" + b"\x00" * 20, "data package of 20 bytes"),  # short
    (b"\x01" + struct.pack(">d6dIi6d", 1.0, *([math.nan] * 6), 2, 1, *([0.0] * 6)), "non-finite"),
    (b"\x07" + b"\x00" * 116, "recipe 7"),
])
def test_broken_data_packages_are_errors_never_numbers(payload, needle):
    def bad(conn, reader):
        _handshake(conn, reader)
        conn.sendall(pack(DATA_PACKAGE, payload))
        time.sleep(1)

    srv, _ = _hostile_server(bad)
    try:
        with pytest.raises(RtdeError, match=needle):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=srv.getsockname()[1], timeout_s=0.5,
                                 connect_timeout_s=2.0)).connect()
    finally:
        srv.close()


@wall_clock
@one_at_a_time
def test_controller_messages_are_surfaced_and_an_error_stops_the_link():
    _, peer = _episode_peer()
    try:
        with RtdeRobot(_cfg(peer)).connect() as robot:
            peer.say("Program pegtube_servo started", 3)
            peer.lockstep = False
            for _ in range(20):
                robot.cycle()
            assert ("info", "Program pegtube_servo started") in robot.stats.messages
            peer.say("C204A3: Protective stop", 1)
            with pytest.raises(RtdeError, match="reports an error: C204A3: Protective stop"):
                for _ in range(50):
                    robot.cycle()
    finally:
        peer.stop()


@wall_clock
@one_at_a_time
def test_the_script_watchdog_stops_the_arm_and_the_adapter_notices():
    robot = ScriptedRobot(period_s=0.008)
    peer = RtdeControllerEmulator(robot, vertical_rotvec=(0, 0, 0), watchdog_s=0.1).start()
    try:
        with RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=125.0,
                                  limits=LOOSE)).connect() as r:
            r.cycle()
            assert peer.script_state == "servoing"
            time.sleep(0.3)  # pegtube stalls: no new set-point for longer than the watchdog
            with pytest.raises(RtdeError, match="program is not running"):
                r.cycle()
    finally:
        peer.stop()
    assert peer.script_state == "stopped"


def test_urscript_waits_for_the_first_set_point_and_has_a_documented_watchdog():
    s = urscript(start_timeout_s=20.0, watchdog_s=0.1)
    assert "while read_input_integer_register(0) == first:" in s  # holds until a new counter
    assert "waited > 2500" in s and "no set-point within 20 s" in s
    assert "while stale < 12:" in s and "stopl(0.5)" in s
    assert "get_actual_joint_positions()" in s  # IK near the actual joints: starts from the actual pose
    # the waits count seconds on every controller generation: sync() is one controller cycle, 8 ms
    # on a CB3 and 2 ms on an e-Series (where 3750 of them would have waited 7.5 s, not 30)
    assert "sync()" not in s and "sleep(0.008)" in s


def test_urscript_times_hold_on_an_e_series_cycle():
    s = urscript(start_timeout_s=30.0, watchdog_s=0.1, servo_time_s=0.002)
    assert "waited > 3750" in s and "sleep(0.008)" in s  # 3750 x 8 ms = 30 s, whatever the cycle
    assert "while stale < 50:" in s and "t=0.002" in s  # 50 servoj calls of 2 ms = 0.1 s
    with pytest.raises(pt.PegtubeError, match=r"servo_time_s=0\.003: a whole number of 2 ms"):
        urscript(servo_time_s=0.003)


def test_unreachable_controller():
    with pytest.raises(RtdeError, match="cannot reach the RTDE server"):
        RtdeRobot(RtdeConfig(host="127.0.0.1", port=1, timeout_s=0.5)).connect()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pegtube.cli", *args], capture_output=True, text=True,
                          timeout=300)


PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--outer-radius", "12.65", "--tilt", "7.5"]


@pytest.mark.parametrize("robot", ["kuka-rsi", "ur-rtde"])
def test_cli_insert_dry_run_matches_the_direct_simulation(robot):
    """The real protocol on loopback changes nothing: same episode as the simulator alone."""
    proc = _cli("insert", "--robot", robot, "--dry-run", "--timeout", "5", "--json", *PARTS,
                "--surface-z", "0")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    # the same cell, driven directly, after holding as long as the link's connect phase held it
    sim = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), seed=0)
    hold = sim.read_pose()
    for _ in range(round(rec["extra"]["start_time_s"] / sim.period_s)):
        sim.command(hold)
        sim.cycle()
    direct = InsertionController(sim, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
    assert rec["success"] and direct.success and rec["searches"] == direct.searches
    assert rec["robot_time_s"] == pytest.approx(direct.robot_time_s, abs=0.05)
    assert rec["hole_direction_deg"] == pytest.approx(direct.hole_direction_deg, abs=0.05)


def test_cli_insert_link_errors_are_one_line():
    proc = _cli("insert", "--robot", "ur-rtde", "--host", "127.0.0.1", "--port", "1", *PARTS,
                "--surface-z", "0")
    assert proc.returncode == 1 and "robot link failed: cannot reach the RTDE server" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = _cli("insert", "--robot", "ur-rtde", *PARTS, "--surface-z", "0")
    assert proc.returncode == 2 and "needs --host" in proc.stderr


@one_at_a_time
def test_the_period_is_measured_on_the_controllers_clock():
    """The stream's period is checked on the controller's ``timestamp``, the link's robot time: a
    controller whose clock steps 8 ms a package is refused at 83.3 Hz requested (12 ms) and taken
    at 125 Hz, whatever this PC's clock said of the arrivals."""
    peer = RtdeControllerEmulator(ScriptedRobot(period_s=0.008), vertical_rotvec=(0.0, 0.0, 0.0)).start()
    try:
        with pytest.raises(RtdeError, match=r"^the controller streams every 8\.0 ms on its clock, requested "
                                            r"83\.3333 Hz \(12\.0 ms\)$"):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=1000.0 / 12.0,
                                 vertical_rotvec=(0.0, 0.0, 0.0))).connect()
    finally:
        peer.stop()
    peer = RtdeControllerEmulator(ScriptedRobot(period_s=0.008), vertical_rotvec=(0.0, 0.0, 0.0)).start()
    try:
        with RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=125.0,
                                  vertical_rotvec=(0.0, 0.0, 0.0))).connect() as robot:
            assert robot.stats.period_measured_s == pytest.approx(0.008, abs=1e-12)
    finally:
        peer.stop()
    # a controller clock that does not advance (a frozen timestamp, packages still coming): refused
    peer = RtdeControllerEmulator(ScriptedRobot(period_s=0.0), vertical_rotvec=(0.0, 0.0, 0.0)).start()
    try:
        with pytest.raises(RtdeError, match=r"^the controller streams every 0\.0 ms on its clock"):
            RtdeRobot(RtdeConfig(host="127.0.0.1", port=peer.address[1], frequency_hz=125.0,
                                 vertical_rotvec=(0.0, 0.0, 0.0))).connect()
    finally:
        peer.stop()
