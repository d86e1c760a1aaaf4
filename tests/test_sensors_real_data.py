"""The sensor checks on data shaped like a real box's: integer counts, constant counts with an
advancing sequence, a status from the first record, empty datagrams, a stream that restarts, a box
that falls silent mid-episode. The box is the RDT emulator; the ATI client is pynetft where it can
be (a client pegtube did not write) and pegtube's own. All on 127.0.0.1.
"""

import math
import time

import numpy as np
import pytest

import pegtube as pt
from pegtube.control import FaultKind, InsertionConfig, InsertionController
from pegtube.control.safety import ForceBudget
from pegtube.robots.check import preflight
from pegtube.sensors import (
    FtSensorConfig,
    SensorError,
    SensorRobot,
    open_sensor,
)
from pegtube.sim.peers import RdtSensorEmulator, sim_source

# the box emulator is a thread of this process: at the priority a device with its own CPU has
# one worker runs every test that keeps a wall clock, one after another (make test: --dist loadgroup)
pytestmark = [pytest.mark.usefixtures("realtime_harness"), pytest.mark.xdist_group("realtime"),
              pytest.mark.host_clock]

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
LOAD = np.array([1.5, -2.0, 3.25, 0.1, -0.2, 0.3])
BACKENDS = ["pynetft", "pegtube"]
#: the client in the episodes against the simulated cell. There the box emulator, the cell's physics
#: and the loop share this process's GIL; pynetft's Python dispatcher thread is one more hop per
#: sample, and with it the loop's work per cycle rose to 12-30 ms (a 12 ms cycle) and the same
#: seeded episode ended at random (inserted, 60 N, a stale sample). pegtube's client kept it under
#: 10 ms. pynetft reads every fault below from a box that streams on its own.
EPISODE_BACKEND = "pegtube"


def cfg_for(em, backend, **kw):
    own = {} if backend == "pynetft" else {"counts_per_force": 1e6, "counts_per_torque": 1e6}
    return FtSensorConfig(host="127.0.0.1", port=em.address[1], http_port=em.http_port, backend=backend,
                          **own, **kw)


@pytest.fixture
def box():
    em = RdtSensorEmulator(lambda t: LOAD, rate_hz=1000, noise_n=0.05).start()
    yield em
    em.stop()


def _cell_and_box(**faults):
    from pegtube.sim import Paced, SimCell

    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), seed=0)
    em = RdtSensorEmulator(sim_source(cell), rate_hz=1000, noise_n=0.05).start()
    for k, v in faults.items():
        setattr(em.faults, k, v)
    return cell, Paced(cell), em


def test_a_box_repeating_its_counts_from_the_start_is_refused_at_the_tare():
    """Constant counts, advancing sequence: rotated into the base frame they differ by rounding
    (7.5e-7 N), which once passed for noise and switched the frozen check off; now the tare judges
    the counts themselves and nothing descends."""
    cell, paced, em = _cell_and_box(frozen=True)
    try:
        with open_sensor(cfg_for(em, EPISODE_BACKEND)) as s:
            robot = SensorRobot(paced, s)
            res = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
            assert preflight(robot, InsertionConfig(), 0.5).problems[0].startswith(
                "the F/T sensor shows no noise at all")
    finally:
        em.stop()
    assert not res.success and res.fault == FaultKind.SENSOR and "no noise at all" in res.outcome
    assert "descend" not in res.phase_times_s() and cell.peak_true_force_n < 5.0  # free air only


class FreezeAtContact:
    """The box's DAQ hangs (its counts stop changing, the sequence goes on) at the first contact."""

    def __init__(self, robot, cell, em):
        self.robot, self.cell, self.em = robot, cell, em

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def cycle(self):
        self.robot.cycle()
        if self.cell.in_contact():
            self.em.faults.frozen = True


@pytest.mark.slow
def test_counts_freezing_at_contact_stop_the_descent_within_the_force_budget():
    cell, paced, em = _cell_and_box()
    cfg = InsertionConfig(surface_z_mm=0.0)
    try:
        with open_sensor(cfg_for(em, EPISODE_BACKEND)) as s:
            res = InsertionController(FreezeAtContact(SensorRobot(paced, s), cell, em), PEG, TUBE, cfg).run()
    finally:
        em.stop()
    assert not res.success and res.fault == FaultKind.SENSOR and "frozen" in res.outcome, res.outcome
    budget = ForceBudget.of(cfg, 0.012)
    assert cell.peak_true_force_n <= budget.allowed_n, cell.peak_true_force_n  # 50 N; 125 N before


@pytest.mark.parametrize("backend", BACKENDS)
def test_check_fails_a_frozen_box_in_one_line(box, backend):
    from pegtube.sim import Paced, SimCell

    cell = SimCell(PEG, TUBE, (-7.53, -7.2, 3.0), seed=0)
    with open_sensor(cfg_for(box, backend)) as s:
        box.faults.frozen = True
        time.sleep(0.05)
        rep = preflight(SensorRobot(Paced(cell), s), InsertionConfig(), 1.0)
    assert not rep.ok and len(rep.problems) == 1 and "\n" not in rep.problems[0]
    assert "no noise at all" in rep.problems[0]


def test_counts_that_disagree_with_the_boxs_calibration_page_are_refused_with_pegtubes_client(box):
    """backend = "pegtube" reads the counts from the configuration; the box's netftapi2.xml is
    checked all the same (1000 x off read 1500 N for 1.5 N)."""
    with pytest.raises(SensorError, match=r"calibrated for 1e\+06 counts/N.*configured 1000"):
        open_sensor(FtSensorConfig(host="127.0.0.1", port=box.address[1], http_port=box.http_port,
                                   backend="pegtube", counts_per_force=1000.0, counts_per_torque=1000.0))
    with open_sensor(cfg_for(box, "pegtube")) as s:  # the right counts pass, and it says so
        assert "agree with the box" in s.stats.calibration_checked


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_status_error_from_the_first_record_is_named_at_once(box, backend):
    box.faults.status = 0x80000000
    t0 = time.monotonic()
    with pytest.raises(SensorError, match=r"status|serious"):
        open_sensor(cfg_for(box, backend))
    assert time.monotonic() - t0 < 0.5  # was 2 s (the start timeout), then "no F/T samples"


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_empty_datagram_is_named_and_counted(box, backend):
    with open_sensor(cfg_for(box, backend)) as s:
        s.read()
        box.faults.empty = 1
        with pytest.raises(SensorError, match=r"empty|0 bytes"):
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:
                np.testing.assert_allclose(s.read().raw[:3], LOAD[:3], atol=0.5)
                time.sleep(0.002)
        assert s.stats.wrong_size >= 1


@pytest.mark.parametrize("backend", BACKENDS)
def test_samples_keep_coming_after_a_bias_restarts_the_sequence(box, backend):
    """A bias through pynetft re-sends the start request, and the box numbers the new stream from
    1: every sample used to be dropped as older than the last (by pegtube's check, and by pynetft's
    own). pegtube's client sends the bias alone: its stream goes on."""
    with open_sensor(cfg_for(box, backend)) as s:
        time.sleep(0.3)  # a few hundred records: the sequence is far from 1
        before = s.read().sequence
        s.bias()
        time.sleep(0.2)
        after = s.read()
        np.testing.assert_allclose(after.raw, 0.0, atol=0.3)  # biased
    assert after.age_s < 0.02
    if backend == "pynetft":
        assert after.sequence < before and s.stats.restarts >= 1


def test_a_stream_numbered_anew_after_a_start_request_is_one_restart_whatever_comes_first():
    """After a bias through pynetft (the start request sent again) the box numbers from 1. Whether
    a record of the old stream still arrives first or not, that is one restart and every new sample
    is taken (CI once saw the new stream's first record come first: no restart was counted)."""
    from pegtube.sensors.netft import FtSensor

    # the old stream's records on their way before the new one, none, a repeat of its last one,
    # or one overtaken by the new stream's first: one restart, nothing lost, no fault
    for arrive, taken in (([509, 510, 1, 2, 3], 5), ([1, 2, 3], 3), ([508, 1, 2, 3], 3),
                          ([1, 509, 2, 3], 3)):
        s = FtSensor(FtSensorConfig(host="127.0.0.1", filter_cutoff_hz=None))
        for seq in range(400, 509):
            s._sample(seq, 0, LOAD)
        s._restarted()
        for seq in arrive:
            s._sample(seq, 0, LOAD)
        assert (s.stats.restarts, s.stats.lost, s._latest.seq, s._fault) == (1, 0, 3, None), arrive
        assert s._latest.n == 109 + taken, arrive
    for seq in range(4, 500):  # later, near the old stream's numbers, a real gap is a fault again
        s._sample(seq, 0, LOAD)
    s._sample(530, 0, LOAD)
    assert s._fault is not None and "30 RDT samples missing" in s._fault


@pytest.mark.slow
def test_a_box_falling_silent_mid_episode_is_a_sensor_fault():
    cell, paced, em = _cell_and_box()

    class SilentAtContact(FreezeAtContact):
        def cycle(self):
            self.robot.cycle()
            if self.cell.in_contact():
                self.em.faults.silent = True

    try:
        with open_sensor(cfg_for(em, EPISODE_BACKEND)) as s:
            res = InsertionController(SilentAtContact(SensorRobot(paced, s), cell, em), PEG, TUBE,
                                      InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        em.stop()
    assert not res.success and res.fault == FaultKind.SENSOR, (res.fault, res.outcome)
    assert res.outcome.startswith("sensor fault") and math.isfinite(cell.peak_true_force_n)
    assert cell.peak_true_force_n < 20.0
