"""A UR-controller-side RTDE peer: the server half of RTDE v2 over TCP, driving a backend robot.

It answers the handshake the way a UR controller does: protocol version, controller version
(e-Series 5.x by default, or CB3 3.x, with their frequency limits), output and input recipes in
the order the client asks, any subset of the known variables, a trailing comma tolerated,
unknown names answered NOT_FOUND, registers already taken answered IN_USE. After START it streams
on its own clock at the requested frequency, and every tick runs the pegtube URScript's logic on
the backend: hold until the first new counter value in ``input_int_register_0``, then servo to
``input_double_register_0..5``, and stop once the counter has been stale for the watchdog time
(``runtime_state`` then reads stopped). Text messages can be injected (:meth:`say`).

It is pegtube's own reading of the protocol: the tests also read its stream with the ur-rtde
client library. With ``lockstep=True`` (dry runs), after ``paced_packages`` packages on the real
clock (so the adapter measures the true period at connect) it sends the next package only when
an input package arrived, as fast as the backend simulates.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from collections.abc import Callable
from typing import Any, ClassVar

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
    PackageReader,
    RtdeClosed,
    RtdeConfig,
    data_format,
    pack,
    rot_from_rotvec,
    rotvec_from_rot,
    split_names,
    text_message,
)
from pegtube.sim.peers._clock import OwnClock
from pegtube.units import m_from_mm, mm_from_m

_IN_TYPES = {**{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
             **{f"input_int_register_{i}": "INT32" for i in range(48)},
             **{f"input_bit_register_{i}": "BOOL" for i in range(64, 128)}}


class RtdeControllerEmulator:
    """Serve RTDE clients on ``host:port`` and drive ``backend``; :meth:`start` / :meth:`stop`.

    Args:
        backend: the robot whose state is streamed and which the set-points move.
        vertical_rotvec: the TCP's rotation vector with the peg vertical (default: the adapter's).
        port: 30004 like a controller, or 0 for any free port (tests of pegtube's own adapter).
        version: (major, minor, bugfix, build); major 5 allows 500 Hz, major 3 (CB3) 125 Hz.
        lockstep: see the module doc.
        paced_packages: packages on the real clock before lock-step.
        watchdog_s: the URScript's watchdog.
        corrupt: a hook that may change each outgoing data package's bytes (hostile tests).
    """

    def __init__(self, backend: Robot,
                 vertical_rotvec: tuple[float, float, float] = RtdeConfig.vertical_rotvec, *,
                 host: str = "127.0.0.1", port: int = 0, version: tuple[int, int, int, int] = (5, 15, 0, 1),
                 lockstep: bool = False, paced_packages: int = 40, watchdog_s: float = 0.1,
                 corrupt: Callable[[bytes], bytes] | None = None) -> None:
        self.backend = backend
        self._R_vert = rot_from_rotvec(np.array(vertical_rotvec))
        self.version = version
        self.max_hz = 500.0 if version[0] >= 5 else 125.0
        self.lockstep, self.paced_packages = lockstep, paced_packages
        self.watchdog_s = watchdog_s
        self.corrupt = corrupt
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind((host, port))
        self._srv.listen(2)
        self._srv.settimeout(0.2)
        self.address = self._srv.getsockname()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._outbox: list[bytes] = []
        self._lock = threading.Lock()
        self.packages = 0
        self.inputs_received = 0
        self.error: Exception | None = None
        self.script_state = "waiting"  # waiting -> servoing -> stopped
        self._registers: dict[str, Any] = {}
        self._first_counter: int | None = None
        self._last_counter_change = 0.0
        self._held: set[str] = set()
        self.max_input_gap_s = 0.0  # the longest time between two set-points while servoing
        self.clock = OwnClock(1.0 / 125.0)  # its own late packages and physics steps (when paced)
        self._last_input = math.nan

    # --- lifecycle --------------------------------------------------------------------------
    def start(self) -> RtdeControllerEmulator:
        self._thread = threading.Thread(target=self._serve, name="rtde-peer", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        self._srv.close()

    def say(self, text: str, level: int = 3) -> None:
        """Queue a text message for the client (0 exception, 1 error, 2 warning, 3 info)."""
        with self._lock:
            self._outbox.append(text_message(text, level, "controller"))

    # --- the robot side -------------------------------------------------------------------------
    def _value(self, name: str) -> Any:
        b = self.backend
        if name == "timestamp":
            return b.time_s()
        if name in ("actual_TCP_pose", "target_TCP_pose"):
            p = b.read_pose()
            rv = rotvec_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
            return (m_from_mm(p.x_mm), m_from_mm(p.y_mm), m_from_mm(p.z_mm), *rv)
        if name == "actual_TCP_force":
            w = b.read_wrench(filtered=True)
            return (*w.force_n, *w.torque_nm)
        if name == "runtime_state":
            return 1 if self.script_state == "stopped" else 2
        if name in ("safety_mode", "robot_mode"):
            return 1 if name == "safety_mode" else 7
        if name == "speed_scaling":
            return 1.0
        if name in ("actual_q", "actual_qd", "target_q"):
            return (0.0,) * 6
        if name == "actual_execution_time":
            return 0.5
        return None

    _OUT_TYPES: ClassVar[dict[str, str]] = {
                  "timestamp": "DOUBLE", "actual_TCP_pose": "VECTOR6D", "target_TCP_pose": "VECTOR6D",
                  "actual_TCP_force": "VECTOR6D", "runtime_state": "UINT32", "safety_mode": "INT32",
                  "robot_mode": "INT32", "speed_scaling": "DOUBLE", "actual_q": "VECTOR6D",
                  "actual_qd": "VECTOR6D", "target_q": "VECTOR6D", "actual_execution_time": "DOUBLE"}

    def _script_tick(self) -> None:
        """The pegtube URScript, one servo cycle: wait, servo, or stop on the watchdog."""
        counter = self._registers.get("input_int_register_0")
        now = time.monotonic()
        if self.script_state == "waiting":
            if counter is None:
                return
            if self._first_counter is None:
                self._first_counter = int(counter)
                return
            if counter != self._first_counter:
                self.script_state = "servoing"
                self._last_counter, self._last_counter_change = counter, now
        if self.script_state == "servoing":
            if counter != self._last_counter:
                self._last_counter, self._last_counter_change = counter, now
            elif now - self._last_counter_change > self.watchdog_s and not self.lockstep:
                self.script_state = "stopped"  # stopl: the arm holds where it is
                return
            r = self._registers
            v = np.array([r.get(f"input_double_register_{i}", 0.0) for i in range(6)], float)
            tilt, az = tool_from_rot(rot_from_rotvec(v[3:]) @ self._R_vert.T)
            self.backend.command(ToolPose(mm_from_m(v[0]), mm_from_m(v[1]), mm_from_m(v[2]), tilt, az))

    # --- the server --------------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._srv.accept()
            except (TimeoutError, OSError):
                continue
            try:
                self._session(conn)
            except (RtdeClosed, ConnectionError):
                pass  # the client went away: wait for the next one
            except Exception as exc:
                if not self._stop.is_set():
                    self.error = exc
            finally:
                conn.close()

    def _session(self, conn: socket.socket) -> None:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(2.0)
        reader = PackageReader(conn)
        out_names: list[str] = []
        out_fmt = ""
        in_names: list[str] = []
        in_fmt = ""
        period = 1.0 / 125.0
        streaming = False
        next_t = time.perf_counter()
        got_input = False
        while not self._stop.is_set():
            got = reader.next(time.monotonic() + 0.0005)
            if got is not None:
                t, body = got
                if t == REQUEST_PROTOCOL_VERSION:
                    ok = len(body) == 2 and struct.unpack(">H", body)[0] == 2
                    conn.sendall(pack(t, b"\x01" if ok else b"\x00"))
                elif t == GET_URCONTROL_VERSION:
                    conn.sendall(pack(t, struct.pack(">IIII", *self.version)))
                elif t == SETUP_OUTPUTS:
                    freq = struct.unpack(">d", body[:8])[0] if len(body) >= 8 else -1.0
                    names = split_names(body[8:])
                    types = [self._OUT_TYPES.get(n, "NOT_FOUND") for n in names]
                    ok = 0 < freq <= self.max_hz and "NOT_FOUND" not in types
                    if not 0 < freq <= self.max_hz:
                        conn.sendall(text_message(f"RTDE: frequency {freq:g} Hz is not allowed (max "
                                                  f"{self.max_hz:g})", 2, "RTDE"))
                    if ok:
                        out_names, out_fmt, period = names, data_format(types), 1.0 / freq
                        self.clock = OwnClock(period)
                    conn.sendall(pack(t, bytes([1 if ok else 0]) + ",".join(types).encode()))
                elif t == SETUP_INPUTS:
                    names = split_names(body)
                    types = ["IN_USE" if n in self._held else _IN_TYPES.get(n, "NOT_FOUND") for n in names]
                    ok = all(ty not in ("IN_USE", "NOT_FOUND") for ty in types)
                    if ok:
                        in_names, in_fmt = names, data_format(types)
                        self._held |= set(names)
                    conn.sendall(pack(t, bytes([2 if ok else 0]) + ",".join(types).encode()))
                elif t == START:
                    streaming = bool(out_names)
                    conn.sendall(pack(t, b"\x01" if streaming else b"\x00"))
                    next_t = time.perf_counter()
                elif t == PAUSE:
                    streaming = False
                    conn.sendall(pack(t, b"\x01"))
                elif t == DATA_PACKAGE and in_names and body and body[0] == 2:
                    if len(body) - 1 == struct.calcsize(in_fmt):
                        self._registers.update(zip(in_names, struct.unpack(in_fmt, body[1:]), strict=True))
                        self.inputs_received += 1
                        got_input = True
                        now = time.monotonic()
                        if self.script_state == "servoing" and math.isfinite(self._last_input):
                            self.max_input_gap_s = max(self.max_input_gap_s, now - self._last_input)
                        self._last_input = now
            with self._lock:
                outbox, self._outbox = self._outbox, []
            for m in outbox:
                conn.sendall(m)
            if not streaming:
                continue
            paced = not self.lockstep or self.packages < self.paced_packages
            due = time.perf_counter() >= next_t if paced else got_input
            if not due:
                continue
            got_input = False
            due_t = next_t
            next_t = max(next_t + period, time.perf_counter() - period)
            self._script_tick()
            step_s = self.clock.cycle(self.backend)
            vals: list[Any] = []
            for n in out_names:
                v = self._value(n)
                vals.extend(v if isinstance(v, tuple) else (v,))
            data = struct.pack(">B", 1) + struct.pack(out_fmt, *vals)
            if self.corrupt is not None:
                data = self.corrupt(data)
            conn.sendall(pack(DATA_PACKAGE, data))
            if paced:
                self.clock.sent(due_t, time.perf_counter(), step_s)
            self.packages += 1
        self._held.clear()
