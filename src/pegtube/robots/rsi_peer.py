"""A KUKA-side RSI peer: it speaks the controller's half of the protocol over UDP.

It sends ``<Rob>`` packets with the pose and the F/T of a backend robot (a :class:`SimCell`, or
any :class:`pegtube.control.Robot`). It waits for each ``<Sen>`` answer, checks that the IPOC is
echoed, and applies the absolute ``RKorr`` correction to the backend, as RSI_MOVECORR does. Like
the real controller, it gives up after ``max_late`` missed answers in a row.

Use it for a dry run of :class:`pegtube.robots.kuka_rsi.RsiRobot` with no robot, or in tests. The
exchange runs lock-step (the next packet goes out when the answer arrives, as fast as the backend
simulates) or, with ``realtime=True``, on the RSI clock.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from pegtube.control.robot import Robot, ToolPose, rot_from_tool, tool_from_rot
from pegtube.robots.kuka_rsi import (
    RsiError,
    abc_from_rot,
    parse_sen,
    rot_from_abc,
)


class RsiControllerEmulator:
    """The controller side of RSI, driving ``backend``; run it with :meth:`start` / :meth:`stop`."""

    def __init__(self, backend: Robot, target: tuple[str, int],
                 vertical_abc_deg: tuple[float, float, float] = (0.0, 0.0, 0.0), *,
                 realtime: bool = False, answer_timeout_s: float = 0.5, max_late: int = 3) -> None:
        self.backend = backend
        self.target = target
        self._R_vert = rot_from_abc(*vertical_abc_deg)
        self.realtime = realtime
        self.max_late = max_late
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.settimeout(answer_timeout_s)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.packets = 0
        self.late = 0
        self.error: Exception | None = None
        p = backend.read_pose()
        self._start = self._xyzabc(p)
        self._ipoc = 1_000_000

    def _xyzabc(self, p: ToolPose) -> np.ndarray:
        a, b, c = abc_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
        return np.array([p.x_mm, p.y_mm, p.z_mm, a, b, c])

    def _packet(self) -> bytes:
        p = self.backend.read_pose()
        x, y, z, a, b, c = self._xyzabc(p)
        raw = self.backend.read_wrench(filtered=False)
        flt = self.backend.read_wrench(filtered=True)

        def ft(tag: str, w: object) -> str:
            f, t = w.force_n, w.torque_nm  # type: ignore[attr-defined]
            return (f'<{tag} Fx="{f[0]:.4f}" Fy="{f[1]:.4f}" Fz="{f[2]:.4f}" Tx="{t[0]:.5f}" '
                    f'Ty="{t[1]:.5f}" Tz="{t[2]:.5f}"/>')

        return (f'<Rob Type="KUKA"><RIst X="{x:.4f}" Y="{y:.4f}" Z="{z:.4f}" A="{a:.5f}" B="{b:.5f}" '
                f'C="{c:.5f}"/>{ft("FTS", raw)}{ft("FTSF", flt)}<Delay D="0"/>'
                f"<IPOC>{self._ipoc}</IPOC></Rob>").encode()

    def _run(self) -> None:
        period = self.backend.period_s
        next_t = time.perf_counter()
        try:
            while not self._stop.is_set():
                self._sock.sendto(self._packet(), self.target)
                self.packets += 1
                try:
                    data, _ = self._sock.recvfrom(65536)
                    korr, ipoc = parse_sen(data.decode("utf-8", "replace"))
                    if ipoc != self._ipoc:
                        raise RsiError(f"answer echoes IPOC {ipoc}, expected {self._ipoc}")
                    self.late = 0
                    x, y, z, a, b, c = self._start + np.array(korr)
                    tilt, az = tool_from_rot(rot_from_abc(a, b, c) @ self._R_vert.T)
                    self.backend.command(ToolPose(x, y, z, tilt, az))
                except TimeoutError:
                    self.late += 1
                    if self.late >= self.max_late:
                        raise RsiError(f"{self.late} RSI answers missed in a row: motion stopped") from None
                self.backend.cycle()
                self._ipoc += round(period * 1000)
                if self.realtime:
                    next_t += period
                    time.sleep(max(0.0, next_t - time.perf_counter()))
        except Exception as exc:
            if not self._stop.is_set():
                self.error = exc

    def start(self) -> RsiControllerEmulator:
        self._thread = threading.Thread(target=self._run, name="rsi-peer", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._sock.close()
