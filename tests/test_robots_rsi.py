"""The KUKA RSI adapter against RSIPI's EchoServer (a controller emulator pegtube did not write),
against pegtube's own controller peer, and against hostile and broken input.

Everything runs on 127.0.0.1. RSIPI runs in a subprocess whose socket bind is kept on loopback.
"""

import contextlib
import json
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import InsertionConfig, InsertionController, ToolPose
from pegtube.control.robot import rot_from_tool, tool_from_rot
from pegtube.robots import GuardLimits, RsiConfig, RsiError, RsiRobot
from pegtube.robots.kuka_rsi import abc_from_rot, format_sen, parse_rob, parse_sen, rot_from_abc
from pegtube.robots.robot_files import krl_program, rsi_ethernet_config
from pegtube.sim import CellConfig, SimCell
from pegtube.sim.peers import RsiControllerEmulator

# one worker runs every test that keeps a wall clock, one after another (make test: --dist loadgroup)
# the controller's emulator is a thread of this process: at the priority a KRC's real-time OS gives
pytestmark = [pytest.mark.usefixtures("realtime_harness"), pytest.mark.xdist_group("realtime")]

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
VERTICAL = (0.0, 180.0, 0.0)  # a tool pointing down, as on a real flange
PEERS = Path(__file__).parent / "peers"


def lo(**kw):
    """An adapter on loopback; keyword arguments named like :class:`GuardLimits` fields go to its limits."""
    limits = {k: kw.pop(k) for k in [k for k in kw if k in GuardLimits.__dataclass_fields__]}
    base = dict(bind_host="127.0.0.1", bind_port=0, vertical_abc_deg=VERTICAL, timeout_s=5.0,
                limits=GuardLimits(**limits))
    base.update(kw)
    return RsiConfig(**base)


# --- formats and frames --------------------------------------------------------------------------
def test_abc_round_trip_and_tool_orientation():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b, c = rng.uniform(-180, 180), rng.uniform(-89, 89), rng.uniform(-180, 180)
        R = rot_from_abc(a, b, c)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rot_from_abc(*abc_from_rot(R)), R, atol=1e-9)
        tilt, az = rng.uniform(0.1, 40), rng.uniform(0, 360)
        t2, a2 = tool_from_rot(rot_from_tool(tilt, az))
        assert t2 == pytest.approx(tilt, abs=1e-9)
        assert (a2 - az + 180) % 360 - 180 == pytest.approx(0, abs=1e-9)
    R = rot_from_tool(7.5, 90.0)  # no spin: the axis leans in the vertical plane through azimuth
    assert R[:, 2] == pytest.approx([0, math.sin(math.radians(7.5)), math.cos(math.radians(7.5))])


def test_packet_formats():
    pkt = parse_rob('<Rob Type="KUKA"><RIst X="1" Y="2" Z="3" A="4" B="5" C="6"/>'
                    '<FTS Fx="0.1" Fy="0" Fz="5.5" Tx="0" Ty="0" Tz="0"/><Delay D="2"/>'
                    "<IPOC>77</IPOC></Rob>")
    assert pkt.pose[2] == 3 and pkt.ft[2] == 5.5 and pkt.ft_filtered is None and pkt.ipoc == 77
    assert pkt.delay == 2 and pkt.correction is None
    korr, ipoc, sentype, stop = parse_sen(format_sen((1, 2, 3, 0.1, 0.2, 0.3), 99, "PEGTUBE", "Stop", True))
    assert korr == pytest.approx((1, 2, 3, 0.1, 0.2, 0.3)) and ipoc == 99 and sentype == "PEGTUBE" and stop
    for bad, needle in [("<Rob><IPOC>1</IPOC></Rob>", "missing"),
                        ('<Rob><RIst X="1" Y="2" Z="nan" A="0" B="0" C="0"/><IPOC>1</IPOC></Rob>',
                         "non-finite"),
                        ('<Rob><RIst X="1" Y="2" A="0" B="0" C="0"/><IPOC>1</IPOC></Rob>', "lacks"),
                        ('<Rob><RIst X="1" Y="2" Z="x" A="0" B="0" C="0"/><IPOC>1</IPOC></Rob>',
                         "not a number"),
                        ("<Rob " * 10, "malformed")]:
        with pytest.raises(RsiError, match=needle):
            parse_rob(bad)


def test_hostile_xml_is_bounded():
    t0 = time.perf_counter()
    with pytest.raises(RsiError):
        parse_rob(("<RIst " * 11000)[:65507], max_bytes=70000)  # one 64 KiB datagram of '<RIst '
    assert time.perf_counter() - t0 < 0.05
    bomb = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;">]>'
            '<Rob><RIst X="&b;" Y="0" Z="0" A="0" B="0" C="0"/><IPOC>1</IPOC></Rob>')
    with pytest.raises(RsiError, match="malformed"):
        parse_rob(bomb)
    with pytest.raises(RsiError, match="exceeds the 16384-byte cap"):
        parse_rob(b" " * 20000)


# --- against pegtube's controller peer ---------------------------------------------------------
def _session(mode="absolute", peer_mode=None, cell=None, **kw):
    cell = cell or SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    robot = RsiRobot(lo(mode=mode, **kw))
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, mode=peer_mode or mode, realtime=True).start()
    return robot, peer, cell


@pytest.mark.parametrize("mode", ["absolute", "relative"])
def test_full_episode_through_the_rsi_link_in_both_correction_modes(mode):
    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), CellConfig(), seed=3)
    robot = RsiRobot(lo(mode=mode, max_step_mm=1.0))
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, mode=mode).start()
    try:
        with robot:
            robot.connect()
            assert robot.read_pose().z_mm == pytest.approx(cell.read_pose().z_mm, abs=1e-3)
            res = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        peer.stop()
    assert peer.error is None and peer.packets > 500
    assert res.success, res.outcome
    assert robot.stats.malformed == robot.stats.foreign == 0
    final = cell.true_tcp_mm()
    assert math.hypot(final[0], final[1]) < TUBE.inner_radius_mm - PEG.radius_mm + 0.05
    assert res.robot_time_s == pytest.approx(cell.time_s() - res.extra["start_time_s"], abs=0.05)
    assert peer.stopped_by_sensor  # close() ended RSI_MOVECORR with the stop flag


def test_step_limit_is_a_euclidean_norm_from_the_first_cycle():
    robot, peer, _ = _session(max_step_mm=0.1, max_step_deg=0.2)
    try:
        with robot:
            robot.connect()
            p = robot.read_pose()
            robot.command(ToolPose(p.x_mm + 10.0, p.y_mm + 10.0, p.z_mm + 10.0))  # a 17 mm jump asked
            for _ in range(8):
                robot.cycle()
    finally:
        peer.stop()
    sp = np.array(peer.setpoints)[:, :3]  # what the controller was told, cycle by cycle
    steps = np.linalg.norm(np.diff(sp, axis=0), axis=1)
    assert steps.max() <= 0.1 + 2e-4 and np.sum(steps > 0.099) >= 8  # 1e-4 mm: the wire's resolution


def test_targets_outside_the_workspace_or_tilt_are_refused():
    robot, peer, _ = _session(workspace_mm=20.0)
    try:
        with robot:
            robot.connect()
            p = robot.read_pose()
            with pytest.raises(RsiError, match="from the start pose"):
                robot.command(p.moved(x_mm=p.x_mm + 25.0))
            with pytest.raises(RsiError, match=r"refusing tilt 30\.00"):
                robot.command(p.moved(tilt_deg=30.0))
            with pytest.raises(RsiError, match="non-finite"):
                robot.command(p.moved(z_mm=math.nan))
    finally:
        peer.stop()


@pytest.mark.parametrize("adapter,controller", [("absolute", "relative"), ("relative", "absolute")])
def test_a_correction_mode_mismatch_is_stopped_within_a_few_cycles(adapter, controller):
    robot, peer, cell = _session(mode=adapter, peer_mode=controller, max_step_mm=0.5)
    try:
        with robot, pytest.raises(RsiError, match=r"does not follow|runaway") as exc:
            robot.connect()
            p = robot.read_pose()
            robot.command(p.moved(z_mm=p.z_mm + 20.0))
            for _ in range(60):
                robot.cycle()
        moved = cell.read_pose().z_mm - p.z_mm
    finally:
        peer.stop()
    assert "mode" in str(exc.value) and not exc.value.retract
    assert abs(moved) < 5.0  # the runaway (177 mm in 0.48 s unchecked) is stopped early


def test_missing_force_channel_is_a_connect_error_never_zero_newtons():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    robot = RsiRobot(lo())
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, send_ft=False, realtime=True).start()
    try:
        with robot, pytest.raises(RsiError, match="sends no <FTS> element"):
            robot.connect()
    finally:
        peer.stop()
    # with an external sensor (force_tag none) the link connects, and refuses to invent a force
    robot = RsiRobot(lo(force_tag=None, force_filtered_tag=None))
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, send_ft=False, realtime=True).start()
    try:
        with robot:
            robot.connect()
            with pytest.raises(RsiError, match="no F/T on this link"):
                robot.read_wrench()
    finally:
        peer.stop()


def test_wrong_period_is_refused_before_the_first_move():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    robot = RsiRobot(lo(period_s=0.012))
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, realtime=True, period_s=0.004).start()
    try:
        with robot, pytest.raises(RsiError, match=r"sends every [3-7]\.\d ms, configured period_s = 12\.0"):
            robot.connect()
    finally:
        peer.stop()


def test_wrong_sentype_stops_on_the_controllers_delay_count_before_it_breaks_off():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    robot = RsiRobot(lo(sentype="WRONG", delay_stop=10, connect_packets=3))
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, sentype="PEGTUBE", realtime=True,
                                 max_late=100, answer_timeout_s=0.012).start()
    try:
        with robot, pytest.raises(RsiError, match=r"counted \d+ late or rejected answers"):
            robot.connect()
            for _ in range(200):
                robot.cycle()
    finally:
        peer.stop()
    assert peer.error is None  # pegtube stopped first


class _Controller:
    """A hand-driven controller socket for hostile cases."""

    def __init__(self, target):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.bind(("127.0.0.1", 0))
        self.s.settimeout(2.0)
        self.target, self.ipoc = target, 1000

    def send(self, z=100.0, ipoc=None, ft=True, raw=None):
        if raw is None:
            ipoc = self.ipoc if ipoc is None else ipoc
            ftx = '<FTS Fx="0" Fy="0" Fz="1.5" Tx="0" Ty="0" Tz="0"/>' if ft else ""
            raw = (f'<Rob><RIst X="0" Y="0" Z="{z}" A="0" B="180" C="0"/>{ftx}<Delay D="0"/>'
                   f"<IPOC>{ipoc}</IPOC></Rob>").encode()
        self.s.sendto(raw, self.target)

    def answer(self):
        return parse_sen(self.s.recvfrom(65536)[0])


def _connected_by_hand(cfg=None):
    robot = RsiRobot(cfg or lo(connect_packets=3, period_s=0.012, period_tolerance=0.9))
    ctl = _Controller(robot.address)

    def feed():  # the first packet and three more, each answered; the fourth is answered by cycle()
        for k in range(4):
            ctl.send()
            ctl.ipoc += 12
            time.sleep(0.012)
            if k < 3:
                ctl.answer()

    import threading

    th = threading.Thread(target=feed)
    th.start()
    robot.connect()
    th.join()
    return robot, ctl


def test_foreign_malformed_oversized_and_stale_datagrams_are_dropped_and_counted():
    robot, ctl = _connected_by_hand()
    with robot, ctl.s, _Controller(robot.address).s as intruder_sock:
        intruder = _Controller.__new__(_Controller)
        intruder.s, intruder.target, intruder.ipoc = intruder_sock, robot.address, 0
        intruder.send(z=500.0, ipoc=ctl.ipoc + 1000)  # a valid packet from someone else
        ctl.send(raw=b"<Rob><RIst garbage")  # malformed
        ctl.send(raw=("<RIst " * 11000).encode()[:65000])  # 64 KiB of '<RIst ' (the quadratic parse)
        ctl.send(ipoc=ctl.ipoc - 100)  # stale: older than the last packet
        ctl.send(z=100.01)  # the real next packet
        time.sleep(0.05)
        t0 = time.perf_counter()
        robot.cycle()
        assert time.perf_counter() - t0 < 0.1
        assert robot.read_pose().z_mm == pytest.approx(100.01)  # the controller's, not the intruder's
        s = robot.stats
        assert (s.foreign, s.malformed, s.oversized, s.stale) == (1, 1, 1, 1)
        intruder.s.settimeout(0.05)
        with pytest.raises(TimeoutError):
            intruder.s.recvfrom(100)  # never answered


def test_the_newest_packet_is_answered_when_several_are_queued():
    robot, ctl = _connected_by_hand()
    with robot, ctl.s:
        for k in range(5):  # five packets queue up while the PC was busy
            ctl.send(z=100.0 + 0.01 * k, ipoc=ctl.ipoc + 12 * k)
        time.sleep(0.05)
        robot.cycle()
        assert robot.read_pose().z_mm == pytest.approx(100.04) and robot.stats.skipped == 4
        ctl.send(z=100.04, ipoc=ctl.ipoc + 60)
        robot.cycle()  # answers the newest packet (IPOC + 48), then reads the next
        assert [ctl.answer()[1], ctl.answer()[1]] == [ctl.ipoc - 12, ctl.ipoc + 48]


def test_non_finite_pose_or_force_on_the_wire_aborts_within_one_cycle():
    for raw in (b'<Rob><RIst X="0" Y="0" Z="nan" A="0" B="180" C="0"/><FTS Fx="0" Fy="0" Fz="0" Tx="0" '
                b'Ty="0" Tz="0"/><IPOC>5000</IPOC></Rob>',
                b'<Rob><RIst X="0" Y="0" Z="1" A="0" B="180" C="0"/><FTS Fx="0" Fy="0" Fz="inf" Tx="0" '
                b'Ty="0" Tz="0"/><IPOC>5000</IPOC></Rob>'):
        robot, ctl = _connected_by_hand()
        with robot, ctl.s:
            ctl.send(raw=raw)
            with pytest.raises(RsiError, match="non-finite"):
                robot.cycle()


def test_a_packet_without_the_force_element_mid_run_is_an_error():
    robot, ctl = _connected_by_hand()
    with robot, ctl.s:
        ctl.send(ft=False)
        with pytest.raises(RsiError, match="F/T channel is missing"):
            robot.cycle()


def test_a_silent_controller_times_out_and_a_flood_cannot_hold_the_adapter():
    with RsiRobot(lo(connect_timeout_s=0.3)) as lonely, pytest.raises(RsiError, match="no RSI packet within"):
        lonely.connect()
    robot = RsiRobot(lo(connect_timeout_s=0.5))
    flood = _Controller(robot.address)
    import threading

    stop = threading.Event()

    def spam():
        while not stop.is_set():
            flood.send(raw=b"<junk/>")

    th = threading.Thread(target=spam, daemon=True)
    th.start()
    t0 = time.monotonic()
    try:
        with robot, pytest.raises(RsiError):
            robot.connect()
    finally:
        stop.set()
        th.join()
        flood.s.close()
    assert time.monotonic() - t0 < 2.0


def test_restart_while_rsi_holds_a_correction_does_not_jump():
    cell = SimCell(PEG, TUBE, (20.0, 0.0, 5.0), CellConfig().ideal(), seed=0)
    first = RsiRobot(lo())
    port = first.address[1]
    peer = RsiControllerEmulator(cell, first.address, VERTICAL, realtime=True, max_late=200).start()
    try:
        first.connect()
        p = first.read_pose()
        first.command(p.moved(z_mm=p.z_mm + 4.0))
        for _ in range(20):
            first.cycle()
        held_z = first.read_pose().z_mm
        first._sock.close()  # pegtube crashes: no clean stop, RSI still holds the 4 mm
        first._closed = True
        second = RsiRobot(lo(bind_port=port))
        with second:
            second.connect()  # PosCorrMon tells it the correction in use
            zs = []
            for _ in range(10):
                second.cycle()
                zs.append(second.read_pose().z_mm)
    finally:
        peer.stop()
    assert held_z == pytest.approx(p.z_mm + 4.0, abs=0.05)
    assert max(abs(z - held_z) for z in zs) < 0.01  # no jump back by the held correction


# --- against RSIPI's EchoServer ------------------------------------------------------------------
#: RSIPI sleeps its 12 ms between packets: on a busy host its period stretched to 15.6 ms (a KRC's
#: does not), so the adapters that talk to it allow that at connect
RSIPI_PERIOD_TOLERANCE = 0.5


@contextlib.contextmanager
def rsipi(tmp_path, port, mode, ft=True, seconds=30.0):
    """RSIPI's EchoServer in a subprocess on loopback; yields; then its final report (a dict)."""
    # the ethernet configuration pegtube ships for the robot, read by RSIPI's own config parser
    cfg = tmp_path / "RSI_EthernetConfig.xml"
    cfg.write_text(rsi_ethernet_config(RsiConfig(bind_port=port, mode=mode, sentype="PEGTUBE",
                                                 force_tag="FTS" if ft else None), "127.0.0.1"))
    proc = subprocess.Popen([sys.executable, str(PEERS / "rsipi_echo.py"), str(cfg), "--mode", mode,
                             "--delay-ms", "12", "--seconds", str(seconds)], cwd=tmp_path,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    report: dict = {}
    try:
        while True:
            line = proc.stdout.readline()
            if not line:
                raise RuntimeError(f"RSIPI did not start: {proc.stderr.read()}")
            if line.startswith("{"):
                assert json.loads(line)["address"][0] == "127.0.0.1"
                break
        yield report
    finally:
        out, _ = proc.communicate("", timeout=10)
        last = [ln for ln in out.splitlines() if ln.startswith("{")]
        if last:
            report.update(json.loads(last[-1]))


@pytest.mark.parametrize("mode", ["absolute", "relative"])
def test_session_against_rsipi_echo_server_reaches_commanded_moves(tmp_path, mode):
    robot = RsiRobot(lo(mode=mode, sentype="PEGTUBE", vertical_abc_deg=(0.0, 0.0, 0.0), max_step_mm=0.4,
                        period_tolerance=RSIPI_PERIOD_TOLERANCE,
                        max_step_deg=0.3, stop_tag="Stop"))
    with rsipi(tmp_path, robot.address[1], mode) as report, robot:
        robot.connect()
        p0 = robot.read_pose()
        assert (p0.x_mm, p0.y_mm, p0.z_mm) == (0.0, 0.0, 0.0)
        targets = [p0.moved(x_mm=5.0), p0.moved(x_mm=5.0, z_mm=-3.0),
                   p0.moved(x_mm=5.0, z_mm=-3.0, tilt_deg=2.0, azimuth_deg=45.0), p0]
        for tgt in targets:
            robot.command(tgt)
            for _ in range(40):
                robot.cycle()
            m = robot.read_pose()
            # RSIPI reports RIst with 2 decimals
            assert (m.x_mm, m.y_mm, m.z_mm) == pytest.approx((tgt.x_mm, tgt.y_mm, tgt.z_mm), abs=0.011)
            assert m.tilt_deg == pytest.approx(tgt.tilt_deg, abs=0.02)
        n = robot.stats.packets
    assert report["faulty_packets"] == 0 and report["still_running"], report  # every IPOC echoed in time
    assert n > 150 and robot.stats.malformed == robot.stats.foreign == 0
    assert robot.stats.period_measured_s == pytest.approx(0.012, rel=0.25)


def test_absolute_corrections_to_rsipi_in_relative_mode_are_stopped(tmp_path):
    robot = RsiRobot(lo(mode="absolute", sentype="PEGTUBE", vertical_abc_deg=(0.0, 0.0, 0.0),
                        period_tolerance=RSIPI_PERIOD_TOLERANCE))
    with rsipi(tmp_path, robot.address[1], "relative") as report, robot:
        robot.connect()
        p0 = robot.read_pose()
        robot.command(p0.moved(z_mm=10.0))
        with pytest.raises(RsiError, match=r"does not follow|runaway"):
            for _ in range(100):
                robot.cycle()
        z = robot.read_pose().z_mm
    assert z < 6.0, report  # stopped after a few cycles, not at +177 mm


def test_shipped_krl_matches_the_correction_mode_and_the_cycle():
    for mode, call in (("absolute", "RSI_ON(#ABSOLUTE, #IPO)"), ("relative", "RSI_ON(#RELATIVE, #IPO)")):
        krl = krl_program(RsiConfig(mode=mode))
        assert call in krl and "RSI_MOVECORR()" in krl and "RSI_OFF()" in krl
        xml = rsi_ethernet_config(RsiConfig(mode=mode), "10.0.0.2")
        # a late answer must not be applied twice in relative mode: HOLDON 0 there, 1 in absolute
        assert f'RKorr.X" TYPE="DOUBLE" INDX="1" HOLDON="{1 if mode == "absolute" else 0}"' in xml
        assert "<IP_NUMBER>10.0.0.2</IP_NUMBER>" in xml and 'TAG="FTS.Fz"' in xml and "PosCorrMon.C" in xml


def test_the_krl_runs_rsi_at_the_adapters_cycle():
    """The KRL's RSI_ON cycle comes from the adapter's period_s: a 4 ms adapter gets IPO_FAST, and a
    period RSI cannot run is refused in one line instead of a program at the wrong rate."""
    krl = krl_program(RsiConfig(period_s=0.004))
    assert "RSI_ON(#ABSOLUTE, #IPO_FAST)" in krl and "0.4 s at this cycle" in krl
    assert "1.2 s at this cycle" in krl_program(RsiConfig(period_s=0.012))
    with pytest.raises(pt.PegtubeError, match=r"period_s=0.008: an RSI context runs at 0.012 s"):
        krl_program(RsiConfig(period_s=0.008))


class LateDuringTheRotation:
    """pegtube's loop late on purpose: every answer of the rotation goes out 1.5 periods late (a
    stalled PC), until the controller's <Delay> count makes the link stop."""

    def __init__(self, robot, cell):
        self.robot, self.cell, self.late = robot, cell, 0

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def cycle(self):
        if self.cell.in_contact() and self.late < 40:
            self.late += 1
            time.sleep(1.5 * self.robot.period_s)
        self.robot.cycle()


@pytest.mark.slow
def test_after_the_delay_limit_the_peg_is_still_backed_off_the_part():
    """The <Delay> limit once raised in every later cycle too, so the retract never ran and the peg
    was left on the surface (once pressing it at 5 N). It raises once now; the controller, on its own
    clock with its Timeout of 100 late answers, keeps being answered while the peg backs off."""
    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), CellConfig(), seed=3)
    robot = RsiRobot(lo(delay_stop=5))
    slow = LateDuringTheRotation(robot, cell)
    ctrl = InsertionController(slow, PEG, TUBE, InsertionConfig(surface_z_mm=0.0))
    ctrl.prepare()  # before the controller's clock starts
    peer = RsiControllerEmulator(cell, robot.address, VERTICAL, realtime=True).start()  # RSI_ON
    try:
        with robot:
            robot.connect()
            res = ctrl.run()
    finally:
        peer.stop()
    assert not res.success and res.fault == "robot-error" and "late or rejected answers" in res.outcome
    assert res.phases[-1].name == "retract" and not any("retract stopped" in line for line in res.log)
    assert peer.error is None and 5 <= peer.delay < peer.timeout_packets  # RSI never broke off
    assert cell.tcp_in_tube_mm()[2] > 2.0 and not cell.in_contact()  # lifted off the tube
