"""External F/T sensors on Ethernet: ATI Net F/T (through pynetft) and OnRobot / OptoForce DAQs.

A sensor runs its own stream (up to 7 kHz), separate from the robot's cycle (4-12 ms). A receiver
thread keeps the newest sample, its age and its sequence, and runs the real-time low-pass at the
sensor's rate. :meth:`FtSensor.read` never returns a number it cannot vouch for: it raises
:class:`SensorError` when the status word has any error bit, a gap in the RDT sequence is larger
than ``max_gap``, the newest sample is older than ``max_age_s``, a packet had the wrong size, or
the units cannot be converted to N and N m. It counts what it saw (``stats``).

* ATI Net F/T: the well-kept pynetft client (2.1.3) streams and decodes; its calibration comes
  from the box's ``netftapi2.xml`` (or ``counts_per_force`` / ``counts_per_torque``), its
  fail-stop policy turns a serious status into a fault; the torque unit (often N mm) is converted.
* OnRobot HEX / OptoForce: the same request and reply, but a bias toggle (0xFF on, 0x00 off),
  filter and speed commands and fixed counts, none of which pynetft does: pegtube's own client
  (:class:`RdtClient`), which also serves an ATI box when ``backend = "pegtube"``.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pegtube.config_schema import EMPTY_IS_NONE, from_mapping
from pegtube.control.robot import RobotError
from pegtube.errors import PegtubeError, check_choice, check_number
from pegtube.filters import LowPass
from pegtube.sensors.rdt import (
    CMD_BIAS,
    CMD_SET_FILTER,
    CMD_SET_SPEED,
    CMD_START_REALTIME,
    CMD_STOP,
    FORCE_UNITS,
    RECORD_SIZE,
    TORQUE_UNITS,
    Record,
    request,
    status_text,
)

#: a sample at most this many sequence numbers behind the last is a reordered or repeated one
#: (dropped); further behind, the box started counting from anew (a bias restarts the stream)
REORDER_WINDOW = 64
#: how many 0.2 s windows the rate check at connect measures before it refuses the box's rate
RATE_WINDOWS = 3
_FORCE_BY_NAME = {name: f for name, f in FORCE_UNITS.values()}
_TORQUE_BY_NAME = {name: f for name, f in TORQUE_UNITS.values()}
_TORQUE_BY_NAME.update({"Nm": 1.0, "Nmm": 0.001, "N-m": 1.0, "N-mm": 0.001})


class SensorError(RobotError):
    """The F/T sensor failed: a status error, a gap, silence, a wrong packet, unknown units.

    An episode it ends is a sensor fault (``sensor-fault``), as the other sensor checks'.
    """

    fault = "sensor-fault"


@dataclass(frozen=True)
class FtSensorConfig:
    """An external F/T sensor. Lengths mm, angles deg, times s.

    Attributes:
        kind: ``"ati"`` (Net F/T; ``"netft"`` is the same) or ``"onrobot"`` (OnRobot HEX /
            OptoForce Ethernet DAQ).
        host, port: the box (ATI's factory address is 192.168.1.1; RDT port 49152).
        http_port: ATI: where ``netftapi2.xml`` is served (calibration discovery).
        counts_per_force, counts_per_torque: the scaling; ATI: None (``""`` in a cell file) reads
            it from the box.
            OnRobot: 10000 and 100000 by default (OnRobot's EtherDAQ example code; check yours).
        force_unit, torque_unit: the units of given counts (``N``, ``lbf``; ``N-m``, ``N-mm``, ...).
        rate_hz: the stream's expected rate: checked at start, and the low-pass is designed for it.
        filter_cutoff_hz: the real-time low-pass (4th-order Butterworth) at the sensor's rate;
            None (``""`` in a cell file) passes the raw samples.
        max_age_s: the newest sample may be no older than this when read.
        max_gap: more RDT sequence numbers missing at once than this is a fault.
        start_timeout_s: the first sample must arrive within this.
        mount_rotvec_deg: rotation from the sensor frame to the tool frame (rotation vector) [deg].
        mount_offset_mm: the sensor's origin in the tool frame [mm] (moments are moved to the TCP).
        force_sign: +1 if the sensor reads the force the environment applies to the tool; -1 flips.
        backend: ATI only: ``"pynetft"`` (default) or ``"pegtube"`` (the built-in client).
        onrobot_filter: OnRobot's own filter code (0 none; pegtube filters itself).
        onrobot_speed: OnRobot's speed code: one sample every so many ms.
    """

    kind: str = "ati"
    host: str = "192.168.1.1"
    port: int = 49152
    http_port: int = 80
    counts_per_force: float | None = field(default=None, metadata=EMPTY_IS_NONE)
    counts_per_torque: float | None = field(default=None, metadata=EMPTY_IS_NONE)
    force_unit: str = "N"
    torque_unit: str = "N-m"
    rate_hz: float = 1000.0
    filter_cutoff_hz: float | None = field(default=40.0, metadata=EMPTY_IS_NONE)
    max_age_s: float = 0.02
    max_gap: int = 20
    start_timeout_s: float = 2.0
    mount_rotvec_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_sign: float = 1.0
    backend: str = "pynetft"
    onrobot_filter: int = 0
    onrobot_speed: int = 1

    def __post_init__(self) -> None:
        if self.kind == "netft":  # the box's own name
            object.__setattr__(self, "kind", "ati")
        check_choice("kind", self.kind, ("ati", "onrobot"))
        check_choice("backend", self.backend, ("pynetft", "pegtube"))
        if not isinstance(self.host, str) or not self.host:
            raise PegtubeError(f"host={self.host!r}: the sensor box's address is required")
        check_number("port", self.port, lo=0, hi=65535, integer=True)
        check_number("http_port", self.http_port, lo=1, hi=65535, integer=True)
        for name in ("counts_per_force", "counts_per_torque"):
            if getattr(self, name) is not None:
                check_number(name, getattr(self, name), lo=0.0, lo_open=True, hi=1e12)
        check_choice("force_unit", self.force_unit, tuple(_FORCE_BY_NAME))
        check_choice("torque_unit", self.torque_unit, tuple(_TORQUE_BY_NAME))
        check_number("rate_hz", self.rate_hz, lo=1.0, hi=10_000.0)
        if self.filter_cutoff_hz is not None:
            check_number("filter_cutoff_hz", self.filter_cutoff_hz, lo=0.0, lo_open=True,
                         hi=0.5 * self.rate_hz, hi_open=True)
        for name in ("max_age_s", "start_timeout_s"):
            check_number(name, getattr(self, name), lo=0.0, lo_open=True, hi=60.0)
        check_number("max_gap", self.max_gap, lo=0, hi=10**6, integer=True)
        for name in ("mount_rotvec_deg", "mount_offset_mm"):
            v = getattr(self, name)
            if len(v) != 3:
                raise PegtubeError(f"{name}={v!r}: three numbers")
            for x in v:
                check_number(name, x, lo=-1e4, hi=1e4)
        if self.force_sign not in (1, -1, 1.0, -1.0):
            raise PegtubeError(f"force_sign={self.force_sign!r}: allowed 1 or -1")
        check_number("onrobot_filter", self.onrobot_filter, lo=0, hi=6, integer=True)
        check_number("onrobot_speed", self.onrobot_speed, lo=1, hi=255, integer=True)

    def scaling(self) -> tuple[float, float] | None:
        """(counts per N, counts per N m) if known from the configuration, else None."""
        cpf, cpt = self.counts_per_force, self.counts_per_torque
        if self.kind == "onrobot":
            cpf, cpt = cpf or 10_000.0, cpt or 100_000.0
        if cpf is None or cpt is None:
            return None
        # counts per unit / (N, N m per unit) = counts per N, per N m
        return cpf / _FORCE_BY_NAME[self.force_unit], cpt / _TORQUE_BY_NAME[self.torque_unit]

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "ft") -> FtSensorConfig:
        """From a cell file's ``[ft]`` table (see :func:`pegtube.config_schema.from_mapping`)."""
        return from_mapping(cls, data, where)


@dataclass
class FtStats:
    """What the sensor's stream did."""

    received: int = 0
    lost: int = 0  # RDT sequence numbers never seen
    restarts: int = 0  # the sequence started from anew
    largest_gap: int = 0
    wrong_size: int = 0
    foreign: int = 0
    rate_measured_hz: float = math.nan
    calibration: str = ""
    calibration_checked: str = ""
    last_status: int = 0


@dataclass(frozen=True)
class FtSample:
    """The newest sample, in the sensor frame [N, N m]: raw and low-passed, with its age [s], its
    RDT sequence number and the box's own counts (the six integers of the record)."""

    raw: np.ndarray
    filtered: np.ndarray
    age_s: float
    sequence: int
    counts: tuple[int, ...] = ()


@dataclass
class _Latest:
    raw: np.ndarray = field(default_factory=lambda: np.zeros(6))
    filtered: np.ndarray = field(default_factory=lambda: np.zeros(6))
    t: float = -math.inf
    seq: int = -1
    n: int = 0
    counts: tuple[int, ...] = ()


class FtSensor:
    """The common part: the newest sample, the filter, the fault flag, the checks on read."""

    def __init__(self, cfg: FtSensorConfig) -> None:
        self.cfg = cfg
        self.stats = FtStats()
        self._latest = _Latest()
        self._lock = threading.Lock()
        self._fault: str | None = None
        self._lp = LowPass(cfg.filter_cutoff_hz, cfg.rate_hz) if cfg.filter_cutoff_hz else None
        if self._lp is not None:  # compile (or load) the filter now, not in the stream's first callback
            LowPass(cfg.filter_cutoff_hz or 1.0, cfg.rate_hz)(np.zeros((1, 6)))
        self._prev_seq: int | None = None
        self._restart_from: int | None = None  # the last number before a start request was re-sent
        self._old_last: int | None = None  # the old stream's last number, once the box numbered anew,
        self._old_left = 0  # ... for this many more records of the new stream (its stragglers' time)

    def _sample(self, seq: int, status: int, wrench: np.ndarray, counts: tuple[int, ...] = ()) -> None:
        """One sample from the stream (receiver thread): checks, filter, keep it as the newest."""
        st = self.stats
        st.received += 1
        st.last_status = status
        if status:
            self._fail(f"the sensor reports status {status_text(status)}")
            return
        if self._prev_seq is None and self._restart_from is not None:
            if (self._restart_from - seq) % 2**32 <= REORDER_WINDOW:  # the old stream's, late: compared
                self._prev_seq = self._restart_from
            elif (self._restart_from - seq) % 2**32 < 2**31:  # behind the old stream: numbered anew
                st.restarts += 1
                self._old_last, self._old_left = self._restart_from, REORDER_WINDOW
            self._restart_from = None
        if self._prev_seq is not None:
            gap = (seq - self._prev_seq - 1) % 2**32
            back = (self._prev_seq - seq) % 2**32
            if gap > 2**31 and back <= REORDER_WINDOW:  # a reordered or duplicated packet
                return
            old = self._old_last
            if old is not None and gap > self.cfg.max_gap and (
                    (seq - old) % 2**32 <= REORDER_WINDOW or (old - seq) % 2**32 <= REORDER_WINDOW):
                return  # a record of the stream before the restart, still on its way: dropped
            if gap > 2**31:  # far behind: the box counts from anew (a bias or start request, a reboot)
                st.restarts += 1
                self._old_last, self._old_left = self._prev_seq, REORDER_WINDOW
                gap = 0
            if gap:
                st.lost += gap
                st.largest_gap = max(st.largest_gap, gap)
                if gap > self.cfg.max_gap:
                    self._fail(f"{gap} RDT samples missing at once (allowed {self.cfg.max_gap})")
        self._prev_seq = seq
        if self._old_left:
            self._old_left -= 1
            if not self._old_left:
                self._old_last = None
        if not np.all(np.isfinite(wrench)):
            self._fail("a non-finite value from the sensor")
            return
        w = wrench * self.cfg.force_sign
        filt = self._lp(w[None, :]) if self._lp is not None else w
        with self._lock:
            lt = self._latest
            lt.raw, lt.filtered, lt.t, lt.seq, lt.counts = w, filt.copy(), time.monotonic(), seq, counts
            lt.n += 1

    def _fail(self, why: str) -> None:
        if self._fault is None:
            self._fault = why

    def read(self) -> FtSample:
        """The newest sample, or :class:`SensorError` if it cannot be trusted."""
        self._poll()
        if self._fault is not None:
            raise SensorError(f"F/T sensor at {self.cfg.host}: {self._fault}")
        with self._lock:
            lt = self._latest
            raw, filt, t, seq, counts = lt.raw, lt.filtered, lt.t, lt.seq, lt.counts
        age = time.monotonic() - t
        if age > self.cfg.max_age_s:
            raise SensorError(f"F/T sensor at {self.cfg.host}: no new sample for {1e3 * age:.0f} ms "
                              f"(allowed {1e3 * self.cfg.max_age_s:.0f} ms): the stream stopped or another "
                              "client took it")
        return FtSample(raw.copy(), filt.copy(), age, seq, counts)

    def _poll(self) -> None:
        """Backend-specific health checks (pynetft's fault state)."""

    def _await_first(self) -> None:
        t_end = time.monotonic() + self.cfg.start_timeout_s
        while time.monotonic() < t_end:
            self._poll()  # a status error from the first record: named now, not after the timeout
            if self._fault is not None:
                raise SensorError(f"F/T sensor at {self.cfg.host}: {self._fault}")
            with self._lock:
                n = self._latest.n
            if n >= 5:
                break
            time.sleep(0.002)
        else:
            raise SensorError(f"no F/T samples from {self.cfg.host}:{self.cfg.port} within "
                              f"{self.cfg.start_timeout_s:g} s: is the box on, and the address right?")
        # the box's rate over 0.2 s; a window that disagrees is measured again, twice at most: a
        # box streams at a steady rate, so a lone window off by a quarter is this host holding up
        # the receiver (a hypervisor that took the CPU, seen at 23 % stolen time), not the box
        rates = []
        for _ in range(RATE_WINDOWS):
            t0 = time.monotonic()
            with self._lock:
                n0 = self._latest.n
            time.sleep(0.2)
            with self._lock:
                n1 = self._latest.n
            rates.append((n1 - n0) / (time.monotonic() - t0))
            if self._lp is None or abs(rates[-1] - self.cfg.rate_hz) <= 0.25 * self.cfg.rate_hz:
                break
        else:
            raise SensorError(f"the F/T sensor streams {' / '.join(f'{r:.0f}' for r in rates)} samples/s "
                              f"(over {RATE_WINDOWS} windows of 0.2 s), configured rate_hz = "
                              f"{self.cfg.rate_hz:g}: the low-pass would be wrong")
        self.stats.rate_measured_hz = rates[-1]

    def _restarted(self) -> None:
        """The stream starts again (a bias re-sends the start request): the box may count its
        sequence from anew, so the next sample is not compared with the last (a restart counts if
        it does not follow on)."""
        self._restart_from, self._prev_seq = self._prev_seq, None

    def _check_box_calibration(self) -> None:
        """ATI: with configured counts, compare them with the box's own netftapi2.xml when it serves
        one (whichever client reads the stream): counts 1000x off read 1500 N for 1.5 N."""
        scale = self.cfg.scaling()
        if self.cfg.kind != "ati" or scale is None:
            return
        import urllib.request

        import defusedxml.ElementTree as SafeET

        try:
            with urllib.request.urlopen(f"http://{self.cfg.host}:{self.cfg.http_port}/netftapi2.xml",
                                        timeout=0.5) as resp:
                root = SafeET.fromstring(resp.read(65536))
            cpf, cpt = float(root.findtext("cfgcpf", "nan")), float(root.findtext("cfgcpt", "nan"))
            fu, tu = int(root.findtext("cfgfu", "0")), int(root.findtext("cfgtu", "0"))
        except Exception:
            self.stats.calibration_checked = "the box serves no netftapi2.xml: the configured counts stand"
            return
        if fu in FORCE_UNITS and tu in TORQUE_UNITS:
            box = (cpf / FORCE_UNITS[fu][1], cpt / TORQUE_UNITS[tu][1])
            same = all(math.isclose(a, b, rel_tol=1e-6) for a, b in zip(box, scale, strict=True))
            if not same:
                raise SensorError(f"the box at {self.cfg.host} is calibrated for {box[0]:g} counts/N and "
                                  f"{box[1]:g} counts/N m, configured {scale[0]:g} and {scale[1]:g}: every "
                                  "force would be scaled wrong")
            self.stats.calibration_checked = "the configured counts agree with the box's netftapi2.xml"

    # the protocol of every sensor
    def start(self) -> FtSensor:
        raise NotImplementedError

    def bias(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> FtSensor:
        return self  # open_sensor() returns it started; the context closes it

    def __exit__(self, *exc: object) -> None:
        self.close()


class RdtClient(FtSensor):
    """pegtube's own RDT client (OnRobot / OptoForce, or ATI with ``backend = "pegtube"``).

    The socket is connected to the box: datagrams from anyone else are not delivered to it.
    """

    def __init__(self, cfg: FtSensorConfig) -> None:
        super().__init__(cfg)
        scale = cfg.scaling()
        if scale is None:
            raise PegtubeError("the built-in RDT client needs counts_per_force and counts_per_torque "
                               "(or backend = 'pynetft', which reads them from the box)")
        self._cpf, self._cpt = scale
        self.stats.calibration = f"{self._cpf:g} counts/N, {self._cpt:g} counts/N m (configured)"
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.settimeout(0.05)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> RdtClient:
        cfg = self.cfg
        try:
            self._check_box_calibration()
        except BaseException:
            self._sock.close()
            raise
        try:
            self._sock.connect((cfg.host, cfg.port))
            if cfg.kind == "onrobot":
                self._sock.send(request(CMD_SET_FILTER, cfg.onrobot_filter))
                self._sock.send(request(CMD_SET_SPEED, cfg.onrobot_speed))
            self._sock.send(request(CMD_START_REALTIME, 0))
        except OSError as exc:
            raise SensorError(f"cannot reach the F/T box at {cfg.host}:{cfg.port}: {exc}") from None
        self._thread = threading.Thread(target=self._receive, name="rdt-client", daemon=True)
        self._thread.start()
        try:
            self._await_first()
        except BaseException:
            self.close()
            raise
        return self

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._sock.recv(2048)
            except TimeoutError:
                continue
            except OSError:
                if not self._stop.is_set():
                    self._fail("the F/T socket failed")
                return
            if len(data) != RECORD_SIZE:
                self.stats.wrong_size += 1
                self._fail(f"a packet of {len(data)} bytes (an RDT record has {RECORD_SIZE})")
                continue
            rec = Record.unpack(data)
            self._sample(rec.rdt_sequence, rec.status, rec.wrench(self._cpf, self._cpt), rec.counts)

    def bias(self) -> None:
        """The box's bias: ATI zeroes the current load; OnRobot / OptoForce switch biasing on."""
        self._restarted()
        self._sock.send(request(CMD_BIAS, 0xFF if self.cfg.kind == "onrobot" else 0))

    def close(self) -> None:
        self._stop.set()
        try:
            self._sock.send(request(CMD_STOP, 0))  # the box stops streaming to us
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._sock.close()


class AtiNetFt(FtSensor):
    """An ATI Net F/T box through pynetft: calibration discovery, fail-stop on a serious status."""

    def __init__(self, cfg: FtSensorConfig) -> None:
        super().__init__(cfg)
        import pynetft

        self._pn = pynetft
        override = None
        scale = cfg.scaling()
        if scale is not None:
            override = pynetft.Calibration(scale[0], scale[1], pynetft.ForceUnit.NEWTON,
                                           pynetft.TorqueUnit.NEWTON_METER)
        self._receive_timeout: float = max(0.25, 5 * cfg.max_age_s)
        self._pn_config = pynetft.Config(
            # pynetft's own timeout ends the stream (fail-stop): the age check on read is the tighter one
            sensor_host=cfg.host, rdt_port=cfg.port, http_port=cfg.http_port,
            receive_timeout=self._receive_timeout,
            recovery_policy=pynetft.RecoveryPolicy.FAIL_STOP, calibration_override=override)
        # queue_size: every sample reaches the filter, even when the box sends a burst
        self._client = pynetft.Client(queue_size=1024, config=self._pn_config)
        self._units: tuple[float, float] | None = None
        self._started = False

    def _on_sample(self, s: Any) -> None:
        if self._units is None:
            f = _FORCE_BY_NAME.get(s.force_unit.value)
            t = _TORQUE_BY_NAME.get(s.torque_unit.value)
            if f is None or t is None:
                self._fail(f"units the sensor reports cannot be converted: {s.force_unit.value}, "
                           f"{s.torque_unit.value}")
                return
            self._units = (f, t)
        f, t = self._units
        self._sample(int(s.rdt_sequence), int(s.status),
                     np.r_[np.asarray(s.force, float) * f, np.asarray(s.torque, float) * t],
                     tuple(int(c) for c in s.raw_wrench))

    def start(self) -> AtiNetFt:
        self._check_box_calibration()
        try:
            self._client.start(self._on_sample)
        except Exception as exc:
            raise SensorError(f"cannot start the Net F/T stream at {self.cfg.host}: {exc}") from None
        self._started = True
        try:
            self._await_first()
            conf = self._client.health().sensor_configuration
            if conf is not None:
                c = conf.calibration
                self.stats.calibration = (f"{c.counts_per_force_unit:g} counts/{c.force_unit.value}, "
                                          f"{c.counts_per_torque_unit:g} counts/{c.torque_unit.value} "
                                          f"({conf.source.value})")
        except BaseException:
            self.close()
            raise
        return self

    def _poll(self) -> None:
        h = self._client.health()
        age: float = h.last_record_age if h.last_record_age is not None else math.inf
        if h.fault_code == self._pn.FaultCode.TIMEOUT and age < 0.9 * self._receive_timeout:
            # pynetft reports a datagram it cannot read (an empty one) as a receive timeout; a
            # record this fresh says the stream did not stop
            self.stats.wrong_size += 1
            self._fail(f"an empty or unreadable datagram from the box ({h.last_error}; the last good "
                       f"record is {1e3 * age:.0f} ms old)")
        elif h.fault_code != self._pn.FaultCode.NONE:
            hint = (": the stream stopped or another client took it"
                    if h.fault_code == self._pn.FaultCode.TIMEOUT else "")
            self._fail(f"{h.fault_code.value}: {h.last_error or 'the stream failed'}{hint} (last status "
                       f"{status_text(h.last_status)})")
        if h.malformed_count:
            self.stats.wrong_size = h.malformed_count
            self._fail(f"{h.malformed_count} malformed RDT packet(s) (wrong size)")

    def bias(self) -> None:
        """ATI's software bias: the current load becomes zero.

        pynetft re-sends the start request, and a box that numbers the new stream from 1 then has
        every record dropped by pynetft as out of order until the numbers pass the old ones
        (docs/robots.md, "What stops the episode", gives the count); so if pynetft drops records and none
        arrives in the 30 ms after the old stream's last, the client is started afresh (the bias
        stays in the box).
        """
        self._restarted()
        dropped0 = self._client.health().out_of_order_count
        self._client.bias()
        time.sleep(0.03)  # records of the old stream still on their way are delivered meanwhile
        with self._lock:
            n0 = self._latest.n
        time.sleep(0.03)
        with self._lock:
            flowing = self._latest.n >= n0 + 2
        if not flowing and self._client.health().out_of_order_count > dropped0:
            self.stats.restarts += 1  # the new client's first record is not counted again
            self._restart_from = self._prev_seq = None
            self._client.stop()
            self._client = self._pn.Client(queue_size=1024, config=self._pn_config)
            self._client.start(self._on_sample)
            self._await_first()

    def close(self) -> None:
        if self._started:
            self._client.stop()
            self._started = False


def open_sensor(cfg: FtSensorConfig) -> FtSensor:
    """The right client for the box, started (the first samples arrived, the rate checked).

    Its receiver thread runs at the caller's real-time priority (the control loop's, see
    :func:`pegtube.control.realtime.threads_inherit_priority`): it is on the control path."""
    from pegtube.control.realtime import threads_inherit_priority

    with threads_inherit_priority():
        if cfg.kind == "ati" and cfg.backend == "pynetft":
            return AtiNetFt(cfg).start()
        return RdtClient(cfg).start()
