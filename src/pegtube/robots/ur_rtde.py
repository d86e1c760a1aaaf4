"""Universal Robots RTDE adapter: the :class:`pegtube.control.Robot` protocol over RTDE (TCP 30004).

RTDE (Real-Time Data Exchange, protocol version 2) streams the controller's state at up to 500 Hz
(e-Series; 125 Hz on CB3) and accepts input registers. The adapter subscribes to ``timestamp``,
``actual_TCP_pose``, ``actual_TCP_force`` (unless the force comes from an external sensor),
``runtime_state`` and ``safety_mode``. It writes the Cartesian set-point into
``input_double_register_0..5`` (x, y, z [m], rx, ry, rz [rad, axis-angle], base frame) and a
counter into ``input_int_register_0``. The URScript from :func:`urscript`, started on the robot
first, waits for the first new counter value, servoes to the registers, and stops the arm when the
counter stops changing (its watchdog). The script and the adapter have been run against
the simulation's controller peer (``RtdeControllerEmulator``, in ``sim/peers``) and, for the data
stream, against the ur-rtde client library; never against a physical controller.

What the adapter checks: the controller's version and the frequency it allows; every reply and
data package's size; the measured package period at connect; that the program is running and the
safety mode normal; that nothing non-finite arrives; that the measured pose follows its own model
of the set-point (:class:`pegtube.robots.guard.LinkGuard`, which also limits every step). It reads
the newest data package (queued older ones are dropped), surfaces the controller's text messages
(an error message stops it), and every call has a deadline, so a hostile or broken server cannot
hang it.

This module converts between pegtube's units (mm, deg) and UR's (m, rad) through
:mod:`pegtube.units`; no other code sees UR units. The TCP must be the peg's bottom-cap centre.
``vertical_rotvec`` is the TCP orientation with the peg hanging vertical, e.g. (pi, 0, 0) for a
tool pointing down.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pegtube.config_schema import from_mapping
from pegtube.control.robot import RobotError, ToolPose, Wrench, rot_from_tool, tool_from_rot
from pegtube.errors import PegtubeError, check_bool, check_choice, check_number
from pegtube.robots.guard import (
    LIMITS_MOVED,
    GuardedLink,
    GuardLimits,
    LinkGuard,
    check_limits,
    wait_readable,
)
from pegtube.units import m_from_mm, mm_from_m

# RTDE message types (protocol version 2)
REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

INPUTS = (*(f"input_double_register_{i}" for i in range(6)), "input_int_register_0")
MESSAGE_LEVELS = {0: "exception", 1: "error", 2: "warning", 3: "info"}
RUNTIME_PLAYING = 2
SAFETY_OK = (1, 2)  # NORMAL, REDUCED
MAX_PACKAGE = 4096  # no RTDE package of this recipe comes near it


#: the URScript's waits are counted in steps of this [s]: ``sleep`` and ``servoj`` take seconds,
#: and 8 ms is a whole number of controller cycles on both generations (CB3: one of 8 ms; e-Series:
#: four of 2 ms). A wait counted in ``sync()`` calls (one controller cycle each) would be 4 x
#: shorter on an e-Series than on a CB3.
SCRIPT_STEP_S = 0.008


def urscript(start_timeout_s: float = 30.0, watchdog_s: float = 0.1, servo_time_s: float = SCRIPT_STEP_S,
             lookahead_s: float = 0.05, gain: int = 300) -> str:
    """The robot-side program: run it on the robot, then start pegtube within ``start_timeout_s``.

    It holds still until the adapter writes its first set-point (a new counter value), then
    servoes (``servoj`` on the inverse kinematics of the set-point, near the actual joints, each
    call blocking for ``servo_time_s``) and stops with ``stopl`` once the counter has not changed
    for ``watchdog_s`` (the adapter stopped, crashed or lost the link). The adapter's first
    set-point is the actual pose, so starting never moves the arm. Every wait is counted in
    seconds (``sleep`` and ``servoj``'s time), never in controller cycles, so the script keeps the
    same times on a CB3 (8 ms cycle) and an e-Series (2 ms); ``servo_time_s`` must be a multiple of
    2 ms (the e-Series cycle; servoj's t is at least that).

    Raises:
        PegtubeError: on a servo time that is not a whole number of 2 ms cycles, or a watchdog
            shorter than two servo times.
    """
    check_number("servo_time_s", servo_time_s, lo=0.002, hi=0.1)
    if abs(servo_time_s / 0.002 - round(servo_time_s / 0.002)) > 1e-6:
        raise PegtubeError(f"servo_time_s={servo_time_s:g}: a whole number of 2 ms controller cycles")
    check_number("watchdog_s", watchdog_s, lo=2 * servo_time_s, hi=10.0)
    check_number("start_timeout_s", start_timeout_s, lo=1.0, hi=3600.0)
    start_cycles = max(1, round(start_timeout_s / SCRIPT_STEP_S))
    watchdog_cycles = max(2, round(watchdog_s / servo_time_s))
    return f"""\
# pegtube: servo the TCP to the set-point in input_double_register_0..5 (base frame, m / rad)
# watchdog: stops after {watchdog_s:g} s ({watchdog_cycles} servoj calls of {servo_time_s:g} s) without a new
# input_int_register_0; every wait counts seconds (sleep, servoj), not controller cycles
def pegtube_servo():
  textmsg("pegtube: waiting for the first set-point")
  first = read_input_integer_register(0)
  waited = 0
  while read_input_integer_register(0) == first:
    waited = waited + 1
    if waited > {start_cycles}:
      textmsg("pegtube: no set-point within {start_timeout_s:g} s, stopping")
      halt
    end
    sleep({SCRIPT_STEP_S:g})
  end
  last = read_input_integer_register(0)
  stale = 0
  while stale < {watchdog_cycles}:
    x = read_input_float_register(0)
    y = read_input_float_register(1)
    z = read_input_float_register(2)
    rx = read_input_float_register(3)
    ry = read_input_float_register(4)
    rz = read_input_float_register(5)
    q = get_inverse_kin(p[x, y, z, rx, ry, rz], get_actual_joint_positions())
    servoj(q, t={servo_time_s:g}, lookahead_time={lookahead_s:g}, gain={gain:d})
    n = read_input_integer_register(0)
    if n == last:
      stale = stale + 1
    else:
      stale = 0
    end
    last = n
  end
  textmsg("pegtube: set-points stopped, stopping")
  stopl(0.5)
end
pegtube_servo()
"""


URSCRIPT = urscript()


class RtdeError(RobotError):
    """The RTDE link failed (refused handshake, timeout, malformed package, controller error)."""


class RtdeClosed(RtdeError):
    """The other side closed the connection."""


def rotvec_from_rot(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to an axis-angle vector [rad] (UR's rotation vector)."""
    return np.asarray(Rotation.from_matrix(R).as_rotvec())


def rot_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Axis-angle vector [rad] to a rotation matrix."""
    return np.asarray(Rotation.from_rotvec(np.asarray(v, float)).as_matrix())


# --- framing -----------------------------------------------------------------------------------
def pack(msg_type: int, payload: bytes = b"") -> bytes:
    return struct.pack(">HB", 3 + len(payload), msg_type) + payload


def text_message(text: str, level: int = 3, source: str = "pegtube") -> bytes:
    """A protocol-2 TEXT_MESSAGE: message length, message, source length, source, level."""
    m, s = text.encode()[:255], source.encode()[:255]
    return pack(TEXT_MESSAGE, bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level]))


def parse_text_message(body: bytes) -> tuple[str, str, int]:
    """(message, source, level) of a protocol-2 TEXT_MESSAGE body."""
    try:
        n = body[0]
        msg = body[1:1 + n].decode("utf-8", "replace")
        k = body[1 + n]
        src = body[2 + n:2 + n + k].decode("utf-8", "replace")
        level = body[2 + n + k]
    except IndexError:
        return body.decode("utf-8", "replace"), "", 3
    return msg, src, level


class PackageReader:
    """Reads RTDE packages from a TCP socket with a deadline, buffering partial ones."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock, self.error = sock, RtdeError
        self.buf = b""
        self.due: float | None = None  # when the next package is expected (time.monotonic)

    def _fill(self, deadline: float | None) -> bool:
        """Read what is available (waiting until ``deadline`` if nothing is); False on no data."""
        if deadline is None:
            ready = bool(select.select([self.sock], [], [], 0.0)[0])
        else:
            ready = wait_readable(self.sock, deadline, self.due)
        if not ready:
            return False
        try:
            chunk = self.sock.recv(65536)
        except ConnectionResetError:
            raise RtdeClosed("RTDE: the other side reset the connection") from None
        except OSError as exc:
            raise self.error(f"RTDE: the connection failed: {exc}") from None
        if not chunk:
            raise RtdeClosed("RTDE: the other side closed the connection")
        self.buf += chunk
        return True

    def next(self, deadline: float | None) -> tuple[int, bytes] | None:
        """The next complete package, or None if none is complete by ``deadline`` (None: now)."""
        while True:
            if len(self.buf) >= 3:
                size, t = struct.unpack(">HB", self.buf[:3])
                if size < 3 or size > MAX_PACKAGE:
                    raise self.error(f"RTDE: a package header claims {size} bytes (allowed 3 to "
                                     f"{MAX_PACKAGE})")
                if len(self.buf) >= size:
                    body, self.buf = self.buf[3:size], self.buf[size:]
                    return t, body
            if deadline is not None and time.monotonic() > deadline:
                return None
            if not self._fill(deadline):
                return None


_FMT = {"DOUBLE": "d", "VECTOR6D": "6d", "INT32": "i", "UINT32": "I", "VECTOR3D": "3d", "UINT64": "Q",
        "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I", "BOOL": "?", "UINT8": "B"}


def data_format(types: list[str]) -> str:
    """struct format of a data package body (after the recipe id) for RTDE type names."""
    try:
        return ">" + "".join(_FMT[t] for t in types)
    except KeyError as exc:
        raise RtdeError(f"RTDE: unsupported or unknown variable type {exc.args[0]!r}") from None


def split_names(payload: bytes) -> list[str]:
    """Variable names of a recipe request: comma-separated, a trailing comma allowed (ur-rtde's)."""
    return [n for n in payload.decode("utf-8", "replace").split(",") if n]


# --- configuration -----------------------------------------------------------------------------
@dataclass(frozen=True)
class RtdeConfig:
    """Adapter settings. Lengths mm, angles deg (rad for the rotation vector), times s.

    Attributes:
        host, port: the robot controller (RTDE listens on 30004).
        frequency_hz: output rate requested (at most 125 on CB3, 500 on e-Series).
        vertical_rotvec: TCP orientation (axis-angle, rad) with the peg vertical.
        timeout_s: longest wait for a package in a cycle.
        connect_timeout_s: the whole handshake and the period check must finish within this.
        connect_packages: packages observed (with the hold set-point written) before the first move.
        period_tolerance: relative deviation of the package period allowed at connect, measured on
            the controller's clock (the step of its ``timestamp``).
        force_source: ``"tcp"`` reads ``actual_TCP_force``; ``"none"``: the force comes from an
            external sensor, and reading it here is an error.
        force_sign: +1 if ``actual_TCP_force`` is the force the environment applies to the tool
            (check once by pressing on the tool); -1 flips it.
        require_program: refuse to move unless the controller's program is playing (the URScript).
        limits: the link's limits (:class:`pegtube.robots.guard.GuardLimits`).
    """

    host: str = "127.0.0.1"
    port: int = 30004
    frequency_hz: float = 125.0
    vertical_rotvec: tuple[float, float, float] = (math.pi, 0.0, 0.0)
    timeout_s: float = 0.5
    connect_timeout_s: float = 10.0
    connect_packages: int = 25
    period_tolerance: float = 0.25
    force_source: str = "tcp"
    force_sign: float = 1.0
    require_program: bool = True
    limits: GuardLimits = field(default_factory=GuardLimits)

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host or self.host == "0.0.0.0":
            raise PegtubeError(f"host={self.host!r}: the address of the UR controller is required")
        check_number("port", self.port, lo=1, hi=65535, integer=True)
        check_number("frequency_hz", self.frequency_hz, lo=0.0, hi=500.0, lo_open=True)
        check_choice("force_source", self.force_source, ("tcp", "none"))
        if self.force_sign not in (1, -1, 1.0, -1.0):
            raise PegtubeError(f"force_sign={self.force_sign!r}: allowed 1 or -1")
        for name in ("timeout_s", "connect_timeout_s"):
            check_number(name, getattr(self, name), lo=0.0, lo_open=True, hi=1e4)
        check_number("period_tolerance", self.period_tolerance, lo=0.0, hi=1.0, lo_open=True)
        check_number("connect_packages", self.connect_packages, lo=1, hi=10**6, integer=True)
        check_bool("require_program", self.require_program)
        if not (isinstance(self.vertical_rotvec, tuple | list) and len(self.vertical_rotvec) == 3):
            raise PegtubeError(f"vertical_rotvec={self.vertical_rotvec!r}: three numbers [rad]")
        for v in self.vertical_rotvec:
            check_number("vertical_rotvec", v, lo=-10.0, hi=10.0)
        check_limits(self.limits)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "robot") -> RtdeConfig:
        """From a cell file's ``[robot]`` table (see :func:`pegtube.config_schema.from_mapping`)."""
        return from_mapping(cls, data, where, moved=LIMITS_MOVED)


@dataclass
class RtdeStats:
    """What the link saw (for the log, the check command and the tests)."""

    packages: int = 0
    skipped: int = 0
    controller_version: tuple[int, ...] = ()
    period_measured_s: float = math.nan  # the step of the controller's timestamp at connect [s]
    messages: list[tuple[str, str]] = field(default_factory=list)  # (level, text)


class RtdeRobot(GuardedLink):
    """A UR arm through RTDE. Implements :class:`pegtube.control.Robot`. Run :func:`urscript` on it first.

    Construction only configures; :meth:`connect` loads everything an episode runs for the first
    time (:func:`pegtube.control.warmup.prepare_process`: once the script servoes, a pause of
    0.1 s stops the arm), connects, negotiates and checks the controller, observes
    ``connect_packages`` packages while holding the actual pose, and refuses to continue on
    anything unexpected. :meth:`close` (or leaving the ``with`` block) ends it.
    """

    def __init__(self, config: RtdeConfig | None = None, *, simulated_time: bool = False) -> None:
        self.cfg = config or RtdeConfig()
        #: True against a lock-step peer whose clock waits for the set-points (a dry run)
        self.simulated_time = simulated_time
        self._R_vert = rot_from_rotvec(np.array(self.cfg.vertical_rotvec))
        self.stats = RtdeStats()
        self._sock: socket.socket | None = None
        self._connected = False
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------------------
    def connect(self) -> RtdeRobot:
        """Connect, negotiate, check the controller and the period, and hold the actual pose.

        Returns:
            the robot, connected.

        Raises:
            RtdeError: an unreachable or refusing controller, a wrong period or state, a timeout
                (the link is then closed), or a link already connected or closed.
        """
        if self._connected or self._closed:
            raise RtdeError("the RTDE link is " + ("closed" if self._closed else "already connected"))
        try:
            self._connect()
        except BaseException:
            self.close()
            raise
        return self

    def _connect(self) -> None:
        cfg = self.cfg
        if not self.simulated_time:
            from pegtube.control.warmup import prepare_process

            prepare_process()
        deadline = time.monotonic() + cfg.connect_timeout_s
        try:
            self._sock = socket.create_connection((cfg.host, cfg.port), timeout=cfg.timeout_s)
        except OSError as exc:
            raise RtdeError(f"cannot reach the RTDE server at {cfg.host}:{cfg.port}: {exc}") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock.settimeout(cfg.timeout_s)  # reads wait in select(); a stuck send times out
        self._reader = PackageReader(self._sock)
        self._handshake(deadline)
        self._counter = 0
        self._receive(deadline)
        self._t0 = self._ts
        self._set = self._pose_of(self._pose_m)
        self._target = self._set
        # the period on the controller's clock (its ``timestamp``, the link's robot time): arrival
        # times on this PC's clock measure this PC too, and packages read back to back after a
        # held-up moment once made a dry run's 12 ms stream look like 8.4 ms and refused it
        stamps = [self._ts]
        for _ in range(cfg.connect_packages):
            self._send_setpoint(self._set)
            self._receive(deadline)
            stamps.append(self._ts)
        period = float(np.median(np.diff(stamps)))
        self.stats.period_measured_s = period
        if not abs(period - self.period_s) <= cfg.period_tolerance * self.period_s:
            raise RtdeError(f"the controller streams every {1e3 * period:.1f} ms on its clock, requested "
                            f"{cfg.frequency_hz:g} Hz ({1e3 * self.period_s:.1f} ms)")
        self._check_state()
        self._guard = LinkGuard(self._set, cfg.limits, self.period_s, RtdeError,
                                "check that the pegtube URScript runs and the TCP is the peg's cap centre")
        self._connected = True

    def close(self) -> None:
        """Pause the stream and close (the URScript's watchdog then stops the arm)."""
        if self._closed:
            return
        self._closed = True
        if self._sock is None:
            return
        try:
            self._sock.sendall(pack(PAUSE))
        except OSError:
            pass
        self._sock.close()

    def __enter__(self) -> RtdeRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _need(self) -> None:
        if not self._connected:
            raise RtdeError("not connected: call connect() first")
        if self._closed:
            raise RtdeError("the RTDE link is closed")

    # --- Robot protocol ----------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return 1.0 / self.cfg.frequency_hz

    def time_s(self) -> float:
        self._need()
        return self._ts - self._t0

    def read_pose(self) -> ToolPose:
        self._need()
        return self._pose_of(self._pose_m)

    def read_wrench(self, filtered: bool = True) -> Wrench:
        self._need()
        # RTDE reports the TCP wrench as the controller filters it; raw and filtered are the same
        if self._force is None:
            raise RtdeError("no F/T on this link (force_source = none): read the force from the external "
                            "sensor")
        f = self._force * self.cfg.force_sign
        return Wrench.from_array(f)

    def command(self, pose: ToolPose) -> None:
        """Set the target; it is approached within the step, speed, tilt and workspace limits."""
        self._need()
        self._guard.check_target(pose)
        self._target = pose

    def cycle(self) -> None:
        """Send the next (limited) set-point, then take the newest state package."""
        self._need()
        self._set = self._guard.next_setpoint(self._set, self._target)
        before = self.read_pose()
        self._send_setpoint(self._set)
        self._receive(time.monotonic() + self.cfg.timeout_s)
        self._check_state()
        self._guard.measured(before, self.read_pose())

    def stop(self) -> None:
        """Hold: the target becomes the current set-point."""
        if hasattr(self, "_set"):
            self._target = self._set

    # --- internals ---------------------------------------------------------------------------
    def _pose_of(self, p_m: np.ndarray) -> ToolPose:
        R = rot_from_rotvec(p_m[3:]) @ self._R_vert.T
        tilt, az = tool_from_rot(R)
        return ToolPose(mm_from_m(p_m[0]), mm_from_m(p_m[1]), mm_from_m(p_m[2]), tilt, az)

    def _m_of(self, p: ToolPose) -> np.ndarray:
        rv = rotvec_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
        return np.r_[m_from_mm(p.x_mm), m_from_mm(p.y_mm), m_from_mm(p.z_mm), rv]

    def _send_setpoint(self, p: ToolPose) -> None:
        self._counter = (self._counter + 1) % 2**31
        body = struct.pack(">B6di", self._in_id, *self._m_of(p), self._counter)
        assert self._sock is not None
        try:
            self._sock.sendall(pack(DATA_PACKAGE, body))
        except OSError as exc:
            raise RtdeError(f"RTDE: cannot send the set-point: {exc}") from None

    def _package(self, deadline: float) -> tuple[int, bytes]:
        """The next package other than a text message (those are surfaced), by the deadline."""
        while True:
            got = self._reader.next(deadline)
            if got is None:
                raise RtdeError("RTDE: no reply from the controller in time")
            t, body = got
            if t == TEXT_MESSAGE:
                self._message(body)
                continue
            return t, body

    def _message(self, body: bytes) -> None:
        msg, src, level = parse_text_message(body)
        name = MESSAGE_LEVELS.get(level, str(level))
        self.stats.messages.append((name, msg))
        if level <= 1:
            raise RtdeError(f"the controller reports an {name}: {msg}" + (f" ({src})" if src else ""))

    def _request(self, msg_type: int, payload: bytes, deadline: float) -> bytes:
        assert self._sock is not None
        try:
            self._sock.sendall(pack(msg_type, payload))
        except OSError as exc:
            raise RtdeError(f"RTDE: cannot send to the controller: {exc}") from None
        t, body = self._package(deadline)
        if t != msg_type:
            raise RtdeError(f"RTDE: expected a reply of type {chr(msg_type)!r}, got {chr(t)!r}")
        return body

    def _handshake(self, deadline: float) -> None:
        cfg = self.cfg
        if self._request(REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2), deadline) != b"\x01":
            raise RtdeError("RTDE: the controller refused protocol version 2")
        ver = self._request(GET_URCONTROL_VERSION, b"", deadline)
        if len(ver) != 16:
            raise RtdeError(f"RTDE: a controller version reply of {len(ver)} bytes (16 expected)")
        version = struct.unpack(">IIII", ver)
        self.stats.controller_version = version
        max_hz = 500.0 if version[0] >= 5 else 125.0 if version[0] == 3 else 0.0
        if max_hz == 0.0:
            raise RtdeError(f"RTDE: controller version {'.'.join(map(str, version))} has no RTDE v2")
        if cfg.frequency_hz > max_hz:
            series = "e-Series" if version[0] >= 5 else "CB3"
            raise RtdeError(f"frequency_hz={cfg.frequency_hz:g}: this controller (version "
                            f"{version[0]}.{version[1]}, {series}) streams at most {max_hz:g} Hz")
        outputs = ["timestamp", "actual_TCP_pose", "runtime_state", "safety_mode"]
        if cfg.force_source == "tcp":
            outputs.append("actual_TCP_force")
        self._outputs = outputs
        out = self._request(SETUP_OUTPUTS, struct.pack(">d", cfg.frequency_hz) + ",".join(outputs).encode(),
                            deadline)
        if not out:
            raise RtdeError("RTDE: an empty output recipe reply")
        out_id, out_types = out[0], out[1:].decode("utf-8", "replace").split(",")
        if len(out_types) != len(outputs) or out_id == 0 or "NOT_FOUND" in out_types:
            raise RtdeError(f"RTDE: the controller cannot stream {outputs}: it answered {out_types} "
                            f"(recipe {out_id})")
        expected = {"timestamp": "DOUBLE", "actual_TCP_pose": "VECTOR6D", "actual_TCP_force": "VECTOR6D",
                    "runtime_state": "UINT32", "safety_mode": "INT32"}
        wrong = [f"{n}: {t}" for n, t in zip(outputs, out_types, strict=True) if t != expected[n]]
        if wrong:
            raise RtdeError(f"RTDE: unexpected output types {wrong}")
        self._out_id = out_id
        self._out_fmt = data_format(out_types)
        self._out_size = struct.calcsize(self._out_fmt)
        inp = self._request(SETUP_INPUTS, ",".join(INPUTS).encode(), deadline)
        if not inp:
            raise RtdeError("RTDE: an empty input recipe reply")
        self._in_id, in_types = inp[0], inp[1:].decode("utf-8", "replace").split(",")
        if "IN_USE" in in_types:
            raise RtdeError(f"RTDE: input registers in use by another client: {in_types}")
        if self._in_id == 0 or "NOT_FOUND" in in_types or len(in_types) != len(INPUTS):
            raise RtdeError(f"RTDE: input registers unavailable: {in_types}")
        if self._request(START, b"", deadline) != b"\x01":
            raise RtdeError("RTDE: the controller refused to start streaming")

    def _receive(self, deadline: float) -> None:
        """Wait for a data package by ``deadline``; then take the newest of those queued."""
        t, body = self._package(deadline)
        while t != DATA_PACKAGE:
            t, body = self._package(deadline)
        newest = body
        while True:  # drain: what is complete in the buffer or already on the socket
            got = self._reader.next(None)
            if got is None:
                break
            if got[0] == TEXT_MESSAGE:
                self._message(got[1])
            elif got[0] == DATA_PACKAGE:
                newest = got[1]
                self.stats.skipped += 1
        self._unpack(newest)
        self.stats.packages += 1
        self._reader.due = time.monotonic() + self.period_s

    def _unpack(self, body: bytes) -> None:
        if not body or body[0] != self._out_id:
            got = body[0] if body else None
            raise RtdeError(f"RTDE: a data package for recipe {got}, expected {self._out_id}")
        if len(body) - 1 != self._out_size:
            raise RtdeError(f"RTDE: a data package of {len(body) - 1} bytes, the recipe needs "
                            f"{self._out_size}")
        vals = struct.unpack(self._out_fmt, body[1:])
        named: dict[str, Any] = {}
        i = 0
        for n in self._outputs:
            w = 6 if n in ("actual_TCP_pose", "actual_TCP_force") else 1
            named[n] = vals[i] if w == 1 else np.array(vals[i:i + w], float)
            i += w
        pose = named["actual_TCP_pose"]
        force = named.get("actual_TCP_force")
        if not (math.isfinite(named["timestamp"]) and np.all(np.isfinite(pose))
                and (force is None or np.all(np.isfinite(force)))):
            raise RtdeError("RTDE: a non-finite value in the data package (pose, force or timestamp)")
        self._ts, self._pose_m, self._force = float(named["timestamp"]), pose, force
        self._runtime, self._safety = int(named["runtime_state"]), int(named["safety_mode"])

    def _check_state(self) -> None:
        if self._safety not in SAFETY_OK:
            raise RtdeError(f"the robot is not in normal safety mode (safety_mode {self._safety}: a "
                            "protective or emergency stop?)")
        if self.cfg.require_program and self._runtime != RUNTIME_PLAYING:
            raise RtdeError(f"the robot program is not running (runtime_state {self._runtime}): start the "
                            "pegtube URScript first, or it stopped (its watchdog, or an error on the "
                            "pendant)")
