"""A UR-controller-side RTDE peer: the server half of RTDE v2 over TCP, driving a backend robot.

It answers the handshake the way a UR controller does: protocol version, controller version,
output and input recipes with their types, start. Then it streams ``timestamp``,
``actual_TCP_pose`` and ``actual_TCP_force`` from the backend (a :class:`SimCell`). Each input
package's set-point is applied the way :data:`pegtube.robots.ur_rtde.URSCRIPT` applies it
(servol to the pose), lock-step with the backend's cycle. Unknown variable names come back as
NOT_FOUND, as on a real controller.
"""

from __future__ import annotations

import math
import socket
import struct
import threading

import numpy as np

from pegtube.control.robot import Robot, ToolPose, rot_from_tool, tool_from_rot
from pegtube.robots.ur_rtde import (
    DATA_PACKAGE,
    GET_URCONTROL_VERSION,
    PAUSE,
    REQUEST_PROTOCOL_VERSION,
    SETUP_INPUTS,
    SETUP_OUTPUTS,
    START,
    data_format,
    pack,
    recv_package,
    rot_from_rotvec,
    rotvec_from_rot,
)

_TYPES = {"timestamp": "DOUBLE", "actual_TCP_pose": "VECTOR6D", "actual_TCP_force": "VECTOR6D",
          **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
          **{f"input_int_register_{i}": "INT32" for i in range(48)}}


class RtdeControllerEmulator:
    """Serve one RTDE client on 127.0.0.1 and drive ``backend``; :meth:`start` / :meth:`stop`."""

    def __init__(self, backend: Robot, vertical_rotvec: tuple[float, float, float] = (math.pi, 0, 0)):
        self.backend = backend
        self._R_vert = rot_from_rotvec(np.array(vertical_rotvec))
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.bind(("127.0.0.1", 0))
        self._srv.listen(1)
        self._srv.settimeout(5.0)
        self.address = self._srv.getsockname()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.packages = 0
        self.error: Exception | None = None

    def start(self) -> RtdeControllerEmulator:
        self._thread = threading.Thread(target=self._serve, name="rtde-peer", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        self._srv.close()

    def _state(self) -> bytes:
        p = self.backend.read_pose()
        rv = rotvec_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
        w = self.backend.read_wrench(filtered=True)
        return struct.pack(">B13d", self._out_id, self.backend.time_s(), p.x_mm * 1e-3, p.y_mm * 1e-3,
                           p.z_mm * 1e-3, *rv, *w.force_n, *w.torque_nm)

    def _serve(self) -> None:
        try:
            conn, _ = self._srv.accept()
        except OSError as exc:
            self.error = exc
            return
        conn.settimeout(5.0)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        in_fmt = ""
        streaming = False
        try:
            while not self._stop.is_set():
                t, body = recv_package(conn)
                if t == REQUEST_PROTOCOL_VERSION:
                    conn.sendall(pack(t, b"\x01" if struct.unpack(">H", body)[0] == 2 else b"\x00"))
                elif t == GET_URCONTROL_VERSION:
                    conn.sendall(pack(t, struct.pack(">IIII", 5, 15, 0, 1)))
                elif t == SETUP_OUTPUTS:
                    names = body[8:].decode().split(",")
                    types = [_TYPES.get(n, "NOT_FOUND") for n in names]
                    self._out_id = 1
                    conn.sendall(pack(t, bytes([self._out_id]) + ",".join(types).encode()))
                elif t == SETUP_INPUTS:
                    names = body.decode().split(",")
                    types = [_TYPES.get(n, "NOT_FOUND") if n.startswith("input_") else "NOT_FOUND"
                             for n in names]
                    self._in_id = 2
                    in_fmt = data_format(types)
                    conn.sendall(pack(t, bytes([self._in_id]) + ",".join(types).encode()))
                elif t == START:
                    conn.sendall(pack(t, b"\x01"))
                    streaming = True
                    conn.sendall(pack(DATA_PACKAGE, self._state()))
                    self.packages += 1
                elif t == PAUSE:
                    conn.sendall(pack(t, b"\x01"))
                    return
                elif t == DATA_PACKAGE and streaming and body[0] == self._in_id:
                    vals = struct.unpack(in_fmt, body[1:])
                    x, y, z, rx, ry, rz = vals[:6]
                    tilt, az = tool_from_rot(rot_from_rotvec(np.array([rx, ry, rz])) @ self._R_vert.T)
                    self.backend.command(ToolPose(x * 1e3, y * 1e3, z * 1e3, tilt, az))
                    self.backend.cycle()
                    conn.sendall(pack(DATA_PACKAGE, self._state()))
                    self.packages += 1
        except Exception as exc:  # reported to the caller through .error
            if not self._stop.is_set():
                self.error = exc
        finally:
            conn.close()
