"""Universal Robots RTDE adapter: the :class:`pegtube.control.Robot` protocol over RTDE (TCP 30004).

RTDE (Real-Time Data Exchange, protocol version 2) streams the controller's state at up to 500 Hz
and accepts input registers. The adapter subscribes to ``timestamp``, ``actual_TCP_pose`` and
``actual_TCP_force``. It writes the Cartesian set-point into ``input_double_register_0..5``
(x, y, z [m], rx, ry, rz [rad, axis-angle], in the base frame) and a counter into
``input_int_register_0``. The URScript in :data:`URSCRIPT`, run on the robot, servoes to the
set-point (``servoj`` on the inverse kinematics of the pose, every 8 ms) and stops when the
counter stops changing (a watchdog). The script and the adapter have only been run against
:class:`pegtube.robots.RtdeControllerEmulator`, not against a physical UR controller.

This module converts between pegtube's units (mm, deg) and UR's (m, rad); no other code sees UR
units. The TCP must be the peg's bottom-cap centre. ``vertical_rotvec`` is the TCP orientation
with the peg hanging vertical, e.g. (pi, 0, 0) for a tool pointing down.
"""

from __future__ import annotations

import math
import socket
import struct
from dataclasses import dataclass

import numpy as np

from pegtube.control.robot import ToolPose, Wrench, rot_from_tool, tool_from_rot
from pegtube.errors import PegtubeError

# RTDE message types (protocol version 2)
REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

OUTPUTS = ("timestamp", "actual_TCP_pose", "actual_TCP_force")
INPUTS = (*(f"input_double_register_{i}" for i in range(6)), "input_int_register_0")

URSCRIPT = """\
# pegtube: servo the TCP to the set-point in input_double_register_0..5 (base frame, m / rad)
def pegtube_servo():
  last = read_input_integer_register(0)
  stale = 0
  while stale < 10:
    x = read_input_float_register(0)
    y = read_input_float_register(1)
    z = read_input_float_register(2)
    rx = read_input_float_register(3)
    ry = read_input_float_register(4)
    rz = read_input_float_register(5)
    servoj(get_inverse_kin(p[x, y, z, rx, ry, rz]), t=0.008, lookahead_time=0.05, gain=300)
    n = read_input_integer_register(0)
    if n == last:
      stale = stale + 1
    else:
      stale = 0
    end
    last = n
  end
  stopl(0.5)
end
pegtube_servo()
"""


class RtdeError(RuntimeError):
    """The RTDE link failed (refused handshake, timeout, malformed package)."""


def rotvec_from_rot(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to an axis-angle vector [rad]."""
    c = max(-1.0, min(1.0, (float(np.trace(R)) - 1.0) / 2.0))
    angle = math.acos(c)
    if angle < 1e-12:
        return np.zeros(3)
    if math.pi - angle < 1e-6:  # near 180 deg: the axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        for j in range(3):
            if j != i and R[i, j] + R[j, i] < 0:
                axis[j] = -axis[j]
        return axis / np.linalg.norm(axis) * angle
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2.0 * math.sin(angle))
    return w * angle


def rot_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Axis-angle vector [rad] to a rotation matrix (Rodrigues)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = np.asarray(v) / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


# --- framing -----------------------------------------------------------------------------------
def pack(msg_type: int, payload: bytes = b"") -> bytes:
    return struct.pack(">HB", 3 + len(payload), msg_type) + payload


def recv_package(sock: socket.socket) -> tuple[int, bytes]:
    head = _recv_exact(sock, 3)
    size, msg_type = struct.unpack(">HB", head)
    return msg_type, _recv_exact(sock, size - 3)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        try:
            chunk = sock.recv(n - len(buf))
        except TimeoutError:
            raise RtdeError("RTDE: no data from the controller in time") from None
        if not chunk:
            raise RtdeError("RTDE: the controller closed the connection")
        buf += chunk
    return buf


_FMT = {"DOUBLE": "d", "VECTOR6D": "6d", "INT32": "i", "UINT32": "I", "VECTOR3D": "3d", "UINT64": "Q"}


def data_format(types: list[str]) -> str:
    """struct format of a data package body (after the recipe id) for RTDE type names."""
    try:
        return ">" + "".join(_FMT[t] for t in types)
    except KeyError as exc:
        raise RtdeError(f"RTDE: unsupported or unknown variable type {exc.args[0]!r}") from None


@dataclass(frozen=True)
class RtdeConfig:
    """Adapter settings.

    Attributes:
        host, port: the robot controller (RTDE listens on 30004).
        frequency_hz: output rate requested (125 on CB3, up to 500 on e-Series).
        vertical_rotvec: TCP orientation (axis-angle, rad) with the peg vertical.
        timeout_s: longest wait for a package.
        max_step_mm, max_step_deg: largest set-point change per cycle.
        force_sign: +1 if ``actual_TCP_force`` is the force the environment applies to the tool
            (check once by pressing on the tool); -1 flips it.
    """

    host: str = "192.168.0.10"
    port: int = 30004
    frequency_hz: float = 125.0
    vertical_rotvec: tuple[float, float, float] = (math.pi, 0.0, 0.0)
    timeout_s: float = 1.0
    max_step_mm: float = 0.5
    max_step_deg: float = 0.5
    force_sign: float = 1.0


class RtdeRobot:
    """A UR arm through RTDE. Implements :class:`pegtube.control.Robot`. Run :data:`URSCRIPT` on it."""

    def __init__(self, config: RtdeConfig | None = None) -> None:
        self.cfg = cfg = config or RtdeConfig()
        if not (0.0 < cfg.frequency_hz <= 500.0):
            raise PegtubeError(f"frequency_hz={cfg.frequency_hz!r}: allowed 0 < f <= 500")
        try:
            self._sock = socket.create_connection((cfg.host, cfg.port), timeout=cfg.timeout_s)
        except OSError as exc:
            raise RtdeError(f"cannot reach the RTDE server at {cfg.host}:{cfg.port}: {exc}") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._R_vert = rot_from_rotvec(np.array(cfg.vertical_rotvec))
        self._handshake()
        self._counter = 0
        self._receive()
        self._t0 = self._state[0]
        self._target = self._pose_m.copy()
        self._sent = self._target.copy()

    # --- Robot protocol ----------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return 1.0 / self.cfg.frequency_hz

    def time_s(self) -> float:
        return self._state[0] - self._t0

    def read_pose(self) -> ToolPose:
        p = self._pose_m
        R = rot_from_rotvec(p[3:]) @ self._R_vert.T
        tilt, az = tool_from_rot(R)
        return ToolPose(p[0] * 1e3, p[1] * 1e3, p[2] * 1e3, tilt, az)

    def read_wrench(self, filtered: bool = True) -> Wrench:
        # RTDE reports the TCP wrench as the force the robot feels; the controller filters it
        f = self._force * self.cfg.force_sign
        return Wrench((f[0], f[1], f[2]), (f[3], f[4], f[5]))

    def command(self, pose: ToolPose) -> None:
        vals = (pose.x_mm, pose.y_mm, pose.z_mm, pose.tilt_deg, pose.azimuth_deg)
        if not all(math.isfinite(v) for v in vals):
            raise PegtubeError(f"non-finite set-point {pose}")
        rv = rotvec_from_rot(rot_from_tool(pose.tilt_deg, pose.azimuth_deg) @ self._R_vert)
        self._target = np.r_[pose.x_mm * 1e-3, pose.y_mm * 1e-3, pose.z_mm * 1e-3, rv]

    def cycle(self) -> None:
        """Send the (step-limited) set-point, then wait for the next state package."""
        step = self._target[:3] - self._sent[:3]
        lim = self.cfg.max_step_mm * 1e-3
        self._sent[:3] += np.clip(step, -lim, lim)
        R_s, R_t = rot_from_rotvec(self._sent[3:]), rot_from_rotvec(self._target[3:])
        d = rotvec_from_rot(R_t @ R_s.T)
        ang, lim_r = float(np.linalg.norm(d)), math.radians(self.cfg.max_step_deg)
        if ang > lim_r:
            d *= lim_r / ang
        self._sent[3:] = rotvec_from_rot(rot_from_rotvec(d) @ R_s)
        self._counter += 1
        body = struct.pack(">B6di", self._in_id, *self._sent, self._counter)
        self._sock.sendall(pack(DATA_PACKAGE, body))
        self._receive()

    def stop(self) -> None:
        self.command(self.read_pose())

    def close(self) -> None:
        try:
            self._sock.sendall(pack(PAUSE))
        except OSError:
            pass
        self._sock.close()

    def __enter__(self) -> RtdeRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals ---------------------------------------------------------------------------
    def _request(self, msg_type: int, payload: bytes = b"") -> bytes:
        self._sock.sendall(pack(msg_type, payload))
        while True:
            t, body = recv_package(self._sock)
            if t == msg_type:
                return body
            if t != TEXT_MESSAGE:
                raise RtdeError(f"RTDE: expected a reply of type {chr(msg_type)!r}, got {chr(t)!r}")

    def _handshake(self) -> None:
        if self._request(REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)) != b"\x01":
            raise RtdeError("RTDE: the controller refused protocol version 2")
        self._request(GET_URCONTROL_VERSION)
        out = self._request(SETUP_OUTPUTS, struct.pack(">d", self.cfg.frequency_hz)
                            + ",".join(OUTPUTS).encode())
        self._out_id, out_types = out[0], out[1:].decode().split(",")
        if "NOT_FOUND" in out_types or self._out_id == 0:
            raise RtdeError(f"RTDE: the controller lacks an output of {OUTPUTS}: {out_types}")
        self._out_fmt = data_format(out_types)
        inp = self._request(SETUP_INPUTS, ",".join(INPUTS).encode())
        self._in_id, in_types = inp[0], inp[1:].decode().split(",")
        if "IN_USE" in in_types or "NOT_FOUND" in in_types or self._in_id == 0:
            raise RtdeError(f"RTDE: input registers unavailable (another client uses them?): {in_types}")
        if self._request(START) != b"\x01":
            raise RtdeError("RTDE: the controller refused to start streaming")

    def _receive(self) -> None:
        while True:
            t, body = recv_package(self._sock)
            if t == DATA_PACKAGE and body and body[0] == self._out_id:
                break
        vals = struct.unpack(self._out_fmt, body[1:])
        self._state = vals
        self._pose_m = np.array(vals[1:7])
        self._force = np.array(vals[7:13])
