"""External F/T sensors: the RDT format, the emulated box read by pynetft (a client pegtube did not
write) and by pegtube's own client, every fault as a clear stop, the sensor frame, and a full
episode with the force coming only from the emulated sensor. All on 127.0.0.1.
"""

import math
import time

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import FaultKind, InsertionConfig, InsertionController, ToolPose
from pegtube.sensors import (
    FtSensorConfig,
    SensorError,
    SensorRobot,
    open_sensor,
    tool_from_sensor,
)
from pegtube.sensors.rdt import CMD_BIAS, Record, parse_request, request, status_text
from pegtube.sim.peers import RdtSensorEmulator, sim_source

# the box emulator is a thread of this process: at the priority a device with its own CPU has
# one worker runs every test that keeps a wall clock, one after another (make test: --dist loadgroup)
pytestmark = [pytest.mark.usefixtures("realtime_harness"), pytest.mark.xdist_group("realtime"),
              pytest.mark.host_clock]

LOAD = np.array([1.5, -2.0, 3.25, 0.1, -0.2, 0.3])


def test_rdt_request_and_record_round_trip():
    assert request(CMD_BIAS, 0) == b"\x12\x34\x00\x42\x00\x00\x00\x00"
    assert parse_request(request(0x0002, 10)) == (0x0002, 10) and parse_request(b"\x00" * 8) is None
    rec = Record(7, 9, 0, (1000000, -2000000, 3000000, 100, -200, 300))
    data = rec.pack()
    assert len(data) == 36 and Record.unpack(data) == rec
    np.testing.assert_allclose(rec.wrench(1e6, 1e3), [1, -2, 3, 0.1, -0.2, 0.3])
    assert status_text(0) == "healthy" and "bit 31" in status_text(0x80000000)


@pytest.fixture
def box():
    em = RdtSensorEmulator(lambda t: LOAD, rate_hz=1000, noise_n=0.0, torque_unit=4,
                           counts_per_torque=1000.0).start()  # torques in N mm, as many ATI boxes
    yield em
    em.stop()


def ati(em, **kw):
    return FtSensorConfig(host="127.0.0.1", port=em.address[1], http_port=em.http_port, **kw)


@pytest.mark.parametrize("backend", ["pynetft", "pegtube"])
def test_the_box_reads_back_what_it_sends_in_n_and_n_m(box, backend):
    kw = {} if backend == "pynetft" else {"counts_per_force": 1e6, "counts_per_torque": 1000.0,
                                          "torque_unit": "N-mm"}
    with open_sensor(ati(box, backend=backend, **kw)) as s:
        time.sleep(0.1)
        # the emulated box is a thread of this process: on a loaded machine it can be starved for
        # longer than the 20 ms age limit (seen once: 95 ms), and the read says so, correctly;
        # what this test checks is the values of a fresh sample, so it waits for one (up to 2 s)
        t_end = time.monotonic() + 2.0
        while True:
            try:
                got = s.read()
                break
            except SensorError as exc:
                if "no new sample" not in str(exc) or time.monotonic() > t_end:
                    raise
                time.sleep(0.005)
    np.testing.assert_allclose(got.raw, LOAD, atol=2e-6)  # torque N mm -> N m converted
    np.testing.assert_allclose(got.filtered, LOAD, atol=1e-4)
    assert got.age_s < 0.02 and s.stats.rate_measured_hz == pytest.approx(1000, rel=0.3)
    if backend == "pynetft":
        assert "(sensor)" in s.stats.calibration  # discovered from the box's netftapi2.xml


@pytest.mark.parametrize("backend", ["pynetft", "pegtube"])
@pytest.mark.parametrize("fault,needle", [
    ({"status": 0x80000000}, "status"),
    ({"gap": 200}, "missing at once"),
    # a silent box: pegtube's age check ("no new sample for .. ms") or, if this thread was starved
    # for longer than pynetft's own receive timeout, pynetft's TIMEOUT; both name the stopped stream
    ({"silent": True}, "no new sample|timeout.*the stream stopped"),
    ({"wrong_size": True}, "wrong size|bytes"),
])
def test_each_fault_is_a_clear_stop_never_a_wrong_force(box, backend, fault, needle):
    kw = {} if backend == "pynetft" else {"counts_per_force": 1e6, "counts_per_torque": 1000.0,
                                          "torque_unit": "N-mm"}
    with open_sensor(ati(box, backend=backend, max_gap=20, **kw)) as s:
        s.read()
        for k, v in fault.items():
            setattr(box.faults, k, v)
        with pytest.raises(SensorError, match=needle):
            t_end = time.monotonic() + 5.0  # generous under a loaded CI machine; each fault stops in ms
            while time.monotonic() < t_end:
                w = s.read()
                np.testing.assert_allclose(w.raw, LOAD, atol=2e-6)  # until it stops: never wrong
                time.sleep(0.002)


@pytest.mark.parametrize("backend", ["pynetft", "pegtube"])
def test_a_box_streaming_at_another_rate_than_configured_is_refused_at_connect(backend):
    """A box at 500 samples/s with rate_hz = 1000: the low-pass would be wrong. Every window of
    the rate check sees it (a lone slow window is a held-up host, measured again), and the refusal
    names the rates and the setting."""
    kw = {} if backend == "pynetft" else {"counts_per_force": 1e6, "counts_per_torque": 1000.0,
                                          "torque_unit": "N-mm"}
    em = RdtSensorEmulator(lambda t: LOAD, rate_hz=500, noise_n=0.0, torque_unit=4,
                           counts_per_torque=1000.0).start()
    try:
        with pytest.raises(SensorError, match=r"streams \d+ / \d+ / \d+ samples/s \(over 3 windows "
                                              r"of 0.2 s\), configured rate_hz = 1000"):
            with open_sensor(ati(em, backend=backend, rate_hz=1000.0, **kw)):
                pass
    finally:
        em.stop()


def test_a_second_client_taking_the_stream_stops_the_first(box):
    with open_sensor(ati(box)) as first:
        first.read()
        with open_sensor(ati(box, backend="pegtube", counts_per_force=1e6, counts_per_torque=1000.0,
                             torque_unit="N-mm")) as second:
            second.read()
            time.sleep(0.1)
            with pytest.raises(SensorError, match="another client took it"):
                first.read()
    assert len(box.clients_seen) == 2


def test_configured_counts_that_disagree_with_the_box_are_refused(box):
    with pytest.raises(SensorError, match="calibrated for 1e\\+06 counts/N"):
        open_sensor(ati(box, counts_per_force=1000.0, counts_per_torque=1000.0, torque_unit="N-mm"))


def test_a_wrong_scale_at_run_time_is_caught_by_the_tare():
    """Counts 1000 x too large (a box reconfigured): the tare finds the noise implausible."""
    from pegtube.sim import Paced, SimCell

    peg, tube = pt.Peg(9.42), pt.Tube(9.70, 12.65)
    cell = SimCell(peg, tube, (-7.53, -7.2, 3.0), seed=0)
    em = RdtSensorEmulator(sim_source(cell), rate_hz=1000, noise_n=0.05).start()
    em.faults.scale = 1000.0
    try:
        with open_sensor(FtSensorConfig(host="127.0.0.1", port=em.address[1], http_port=em.http_port)) as s:
            res = InsertionController(SensorRobot(Paced(cell), s), peg, tube,
                                      InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        em.stop()
    assert res.fault == FaultKind.SENSOR and "wrong scaling" in res.outcome


def test_onrobot_box_commands_filter_speed_and_bias_toggle():
    em = RdtSensorEmulator(lambda t: LOAD, rate_hz=1000, noise_n=0.0, kind="onrobot",
                           counts_per_force=10000.0, counts_per_torque=100000.0).start()
    try:
        cfg = FtSensorConfig(kind="onrobot", host="127.0.0.1", port=em.address[1], onrobot_filter=2,
                             onrobot_speed=1)
        with open_sensor(cfg) as s:
            np.testing.assert_allclose(s.read().raw, LOAD, atol=1e-4)
            s.bias()
            time.sleep(0.1)
            np.testing.assert_allclose(s.read().raw, 0.0, atol=1e-4)
        assert (em.filter_code, em.speed_code, em.bias_on) == (2, 1, True)
    finally:
        em.stop()


def test_the_sensor_frame_is_taken_to_the_tool_and_the_base_in_one_place():
    # sensor x along tool y (90 deg about z), sensor origin 100 mm above the TCP
    w = tool_from_sensor((0.0, 0.0, 90.0), (0.0, 0.0, 100.0), np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(w[:3], [0.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(w[3:], np.cross([0, 0, 0.1], [0, 2.0, 0]), atol=1e-12)  # moved to the TCP

    class Still:
        period_s = 0.012

        def read_pose(self):
            return ToolPose(0, 0, 0, tilt_deg=90.0, azimuth_deg=0.0)  # tool z along base x

    class Const:
        cfg = FtSensorConfig(host="x")

        def read(self):
            from pegtube.sensors.netft import FtSample

            v = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
            return FtSample(v, v, 0.003, 1)

    base = SensorRobot(Still(), Const()).read_wrench()
    assert base.force_n == pytest.approx((5.0, 0.0, 0.0), abs=1e-12) and base.age_s == 0.003


@pytest.mark.slow
def test_full_fig5_episode_with_the_force_only_from_the_emulated_net_ft():
    from pegtube.sim import CellConfig, Paced, SimCell

    peg, tube = pt.Peg(9.42), pt.Tube(9.70, 12.65)
    cell = SimCell(peg, tube, (-7.53, -7.2, 3.0), CellConfig(), seed=0)
    em = RdtSensorEmulator(sim_source(cell), rate_hz=1000, noise_n=0.05, torque_unit=4,
                           counts_per_torque=1000.0).start()
    try:
        # pegtube's client: see EPISODE_BACKEND in test_sensors_real_data.py
        with open_sensor(FtSensorConfig(host="127.0.0.1", port=em.address[1], http_port=em.http_port,
                                        backend="pegtube", counts_per_force=1e6, counts_per_torque=1000.0,
                                        torque_unit="N-mm")) as s:
            robot = SensorRobot(Paced(cell), s)
            # the cell's own sensor is never read: it would say zero
            cell.read_wrench = lambda filtered=True: (_ for _ in ()).throw(AssertionError("read the cell"))
            res = InsertionController(robot, peg, tube, InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        em.stop()
    assert res.success, res.outcome
    true = cell.tcp_in_tube_mm()
    assert math.hypot(true[0], true[1]) < tube.inner_radius_mm - peg.radius_mm + 0.05
    assert cell.peak_true_force_n < 50.0
    assert s.stats.received > 8000 and s.stats.largest_gap <= 20
