"""A KUKA-side RSI peer: it speaks the controller's half of the protocol over UDP.

It sends ``<Rob>`` packets with the pose and the F/T of a backend robot (a :class:`SimCell`, or
any :class:`pegtube.control.Robot`), and applies each ``<Sen>`` answer's RKorr to the backend in
the configured correction mode, the way RSIPI's controller emulator does (absolute: the start
pose plus RKorr, angles added; relative: RKorr added to the set-point every cycle). Like a
controller it checks the Sen Type and the echoed IPOC, counts late and rejected answers in
``<Delay>``, holds the correction on a late cycle in absolute mode and applies nothing in
relative mode, reports the correction in use (``<PosCorrMon>``), and breaks off after
``max_late`` faulty cycles in a row or when the answer sets the stop flag.

It is pegtube's own reading of the protocol: the tests run the adapter against RSIPI's
``EchoServer`` as well. Use it for a dry run of :class:`pegtube.robots.kuka_rsi.RsiRobot` with no
robot (:mod:`pegtube.sim.dryrun`), or in tests. Two clocks:

* lock-step (default, dry runs): the first ``paced_packets`` packets go out on the RSI clock (so
  the adapter measures the real period at connect), then the next packet goes out when the answer
  arrives, as fast as the backend simulates; ``max_late`` faulty cycles in a row break RSI off;
* ``realtime=True``, a controller's own clock: packet k goes out at t0 + k period whatever the
  adapter does, and its answer counts only if it arrives within ``answer_window`` periods of the
  send. Every other cycle is late: the correction is held (absolute mode) or nothing is applied
  (relative), ``<Delay>`` counts it, and once ``timeout_packets`` late cycles have been counted
  since RSI_ON, RSI breaks off, as a KRC's ETHERNET object does when its ``Timeout`` parameter
  (100 by default) is reached. The counter is cumulative, not reset by good answers (the rule as
  documented by ros-industrial's kuka_experimental, ``kuka_rsi_hw_interface/krl/README.md``).
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from pegtube.control.robot import Robot, ToolPose, rot_from_tool, tool_from_rot
from pegtube.robots.kuka_rsi import RsiConfig, RsiError, abc_from_rot, parse_sen, rot_from_abc, wrap180
from pegtube.sim.peers._clock import OwnClock


class RsiControllerEmulator:
    """The controller side of RSI, driving ``backend``; run it with :meth:`start` / :meth:`stop`.

    Args:
        backend: the robot whose pose and wrench are sent, and which the corrections move.
        target: the adapter's (host, port).
        vertical_abc_deg: the TCP's A, B, C with the peg vertical (default: the adapter's).
        mode: "absolute" or "relative" (the KRL's RSI_ON argument).
        sentype: the SENTYPE answers must carry (default: the adapter's).
        realtime: run on the RSI clock instead of lock-step.
        answer_timeout_s: how long a cycle waits for its answer.
        max_late: faulty cycles in a row before RSI breaks off.
        send_ft: include FTS/FTSF (False: a controller without the F/T wired in).
        send_correction: include PosCorrMon (the correction in use).
        ipoc_ms: IPOC as a millisecond time stamp (True) or a cycle counter (False).
        period_s: the cycle sent to the adapter (default: the backend's).
        paced_packets: packets sent on the RSI clock before lock-step begins.
        timeout_packets: ``realtime``: late cycles since RSI_ON at which RSI breaks off (the
            ETHERNET object's Timeout).
        answer_window: ``realtime``: an answer must arrive within this fraction of the period.
    """

    def __init__(self, backend: Robot, target: tuple[str, int],
                 vertical_abc_deg: tuple[float, float, float] = RsiConfig.vertical_abc_deg, *,
                 mode: str = RsiConfig.mode, sentype: str = RsiConfig.sentype, realtime: bool = False,
                 answer_timeout_s: float = 0.5, max_late: int = 3, send_ft: bool = True,
                 send_correction: bool = True, ipoc_ms: bool = True, period_s: float | None = None,
                 paced_packets: int = 40, timeout_packets: int = 100, answer_window: float = 0.75) -> None:
        self.backend = backend
        self.target = target
        self._R_vert = rot_from_abc(*vertical_abc_deg)
        self.mode, self.sentype, self.realtime = mode, sentype, realtime
        self.max_late = max_late
        self.send_ft, self.send_correction = send_ft, send_correction
        self.period_s = period_s or backend.period_s
        self.paced_packets = paced_packets
        self.timeout_packets, self.answer_window = timeout_packets, answer_window
        self.clock = OwnClock(self.period_s)  # realtime: its own late sends and physics steps
        self.answer_delays_s: list[float] = []  # realtime: from each send to its valid answer
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.settimeout(answer_timeout_s)
        self.address = self._sock.getsockname()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.packets = 0
        self.late = 0
        self.delay = 0  # the running count of faulty cycles, as <Delay D=..>
        self.stopped_by_sensor = False
        self.error: Exception | None = None
        self.setpoints: list[np.ndarray] = []  # every applied set-point (X..C), for the tests
        p = backend.read_pose()
        self._base = self._xyzabc(p)  # the pose at RSI_ON
        self._set = self._base.copy()
        self._korr = np.zeros(6)
        self._ipoc = 1_000_000
        self._ipoc_step = round(self.period_s * 1000) if ipoc_ms else 1

    def _xyzabc(self, p: ToolPose) -> np.ndarray:
        a, b, c = abc_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
        return np.array([p.x_mm, p.y_mm, p.z_mm, a, b, c])

    def _packet(self) -> bytes:
        x, y, z, a, b, c = self._xyzabc(self.backend.read_pose())
        parts = [f'<Rob Type="KUKA"><RIst X="{x:.4f}" Y="{y:.4f}" Z="{z:.4f}" A="{a:.5f}" B="{b:.5f}" '
                 f'C="{c:.5f}"/>']
        if self.send_ft:
            for tag, filtered in (("FTS", False), ("FTSF", True)):
                w = self.backend.read_wrench(filtered=filtered)
                f, t = w.force_n, w.torque_nm
                parts.append(f'<{tag} Fx="{f[0]:.4f}" Fy="{f[1]:.4f}" Fz="{f[2]:.4f}" Tx="{t[0]:.5f}" '
                             f'Ty="{t[1]:.5f}" Tz="{t[2]:.5f}"/>')
        if self.send_correction:
            k = self._set - self._base
            k[3:] = wrap180(k[3:])
            parts.append('<PosCorrMon ' + " ".join(f'{n}="{v:.4f}"' for n, v in zip("XYZABC", k, strict=True))
                         + "/>")
        parts.append(f'<Delay D="{self.delay}"/><IPOC>{self._ipoc}</IPOC></Rob>')
        return "".join(parts).encode()

    def _apply(self, korr: np.ndarray) -> None:
        if self.mode == "absolute":
            self._set = self._base + korr
        else:
            self._set = self._set + korr
        self.setpoints.append(self._set.copy())
        x, y, z, a, b, c = self._set
        tilt, az = tool_from_rot(rot_from_abc(a, b, c) @ self._R_vert.T)
        self.backend.command(ToolPose(float(x), float(y), float(z), tilt, az))

    def _answer(self, deadline: float | None = None) -> np.ndarray | None:
        """The valid answer to the packet just sent by ``deadline`` (perf_counter), or None."""
        if deadline is None:
            deadline = time.perf_counter() + (self._sock.gettimeout() or 0.5)
        while (left := deadline - time.perf_counter()) > 0:
            self._sock.settimeout(left)
            try:
                data, _ = self._sock.recvfrom(65536)
            except TimeoutError:
                return None
            try:
                korr, ipoc, sentype, stop = parse_sen(data)
            except RsiError:
                return None
            if sentype != self.sentype:
                return None
            if ipoc < self._ipoc:
                continue  # an answer to an earlier packet: discarded, already counted as late
            if ipoc != self._ipoc:
                return None
            if stop:
                self.stopped_by_sensor = True
            return korr
        return None

    def _run(self) -> None:
        next_t = time.perf_counter()
        window = self.answer_window * self.period_s
        try:
            while not self._stop.is_set():
                if self.realtime:  # the controller's clock: packet k at t0 + k period
                    now = time.perf_counter()
                    if now < next_t - 0.002:
                        time.sleep(next_t - 0.002 - now)
                    while time.perf_counter() < next_t:  # a KRC's clock does not wait for a wake-up
                        pass
                    sent = time.perf_counter()
                    self.clock.sent(next_t, sent)
                self._sock.sendto(self._packet(), self.target)
                self.packets += 1
                if self.realtime:
                    korr = self._answer(sent + window)
                    if korr is not None:
                        self.answer_delays_s.append(time.perf_counter() - sent)
                else:
                    korr = self._answer()
                if korr is None:
                    self.late += 1
                    self.delay += 1
                    if self.realtime and self.delay >= self.timeout_packets:
                        raise RsiError(f"{self.delay} late or rejected RSI answers since RSI_ON (ETHERNET "
                                       f"Timeout {self.timeout_packets}): RSI broke off")
                    if not self.realtime and self.late >= self.max_late:
                        raise RsiError(f"{self.late} RSI answers late or rejected in a row: RSI broke off")
                    if self.mode == "relative":
                        korr = np.zeros(6)  # HOLDON = 0: nothing applied this cycle
                    else:
                        korr = self._korr  # HOLDON = 1: the last correction stays
                else:
                    self.late = 0
                    self._korr = korr
                self._apply(korr)
                if self.stopped_by_sensor:
                    return
                self.clock.cycle(self.backend)
                self._ipoc += self._ipoc_step
                if self.realtime:
                    # a fixed clock; a send this emulator itself missed is not made up in a burst
                    next_t = max(next_t + self.period_s, time.perf_counter() - 0.5 * self.period_s)
                elif self.packets <= self.paced_packets:
                    next_t = max(next_t + self.period_s, time.perf_counter())
                    time.sleep(max(0.0, next_t - time.perf_counter()))
                else:
                    next_t = time.perf_counter()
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
            self._thread.join(timeout=3.0)
        self._sock.close()
