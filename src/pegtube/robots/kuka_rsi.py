"""KUKA RobotSensorInterface (RSI) adapter: the :class:`pegtube.control.Robot` protocol over UDP.

The KUKA controller runs an RSI context with an ETHERNET object. Every interpolation cycle (12 ms
in RSI's IPO mode, 4 ms in IPO_FAST) it sends an XML datagram with the actual TCP pose, and it
expects an answer echoing the packet's IPOC within the cycle, or it stops the motion::

    controller -> pegtube:  <Rob Type="KUKA"><RIst X=".." Y=".." Z=".." A=".." B=".." C=".."/>
                            <FTS Fx=".." Fy=".." Fz=".." Tx=".." Ty=".." Tz=".."/>   (optional)
                            <FTSF Fx=".." .../>     (optional: the controller's filtered F/T)
                            <IPOC>4208453</IPOC></Rob>
    pegtube -> controller:  <Sen Type="ImFree"><EStr>pegtube</EStr>
                            <RKorr X=".." Y=".." Z=".." A=".." B=".." C=".."/><IPOC>4208453</IPOC></Sen>

What the robot side must be configured to do (RSI Visual / ethernet config XML): send ``RIst``
in BASE; send the F/T sensor in BASE as an ``FTS`` element, the force on the tool from the
environment in N and N m, if the sensor is wired to the controller; and accept ``RKorr`` as
**absolute** Cartesian corrections (RSI_MOVECORR, absolute mode), in BASE, relative to the pose
at which RSI was switched on. The TCP must be the peg's bottom-cap centre. ``vertical_abc_deg``
is the TCP orientation (KUKA A, B, C) when the peg hangs vertical.

The correction step per cycle is limited (``max_step_mm``, ``max_step_deg``) so that a bad
set-point can never jump the arm. If no packet arrives within ``timeout_s``, :meth:`cycle`
raises :class:`RsiError`; by then the controller has stopped the motion anyway.

Units and frames: KUKA speaks mm and degrees, with A, B, C the Z-Y'-X'' Euler angles. So does
the protocol, and no unit conversion is needed.
"""

from __future__ import annotations

import math
import re
import socket
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter

from pegtube.control.robot import ToolPose, Wrench, rot_from_tool, tool_from_rot
from pegtube.errors import PegtubeError


class RsiError(RuntimeError):
    """The RSI link failed (timeout, malformed packet)."""


def rot_from_abc(a_deg: float, b_deg: float, c_deg: float) -> np.ndarray:
    """KUKA A, B, C (Z-Y'-X'' Euler) to a rotation matrix: Rz(A) Ry(B) Rx(C)."""
    a, b, c = (math.radians(v) for v in (a_deg, b_deg, c_deg))
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def abc_from_rot(R: np.ndarray) -> tuple[float, float, float]:
    """Rotation matrix to KUKA A, B, C [deg] (B in [-90, 90])."""
    b = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(b)) > 1e-9:
        a = math.atan2(R[1, 0], R[0, 0])
        c = math.atan2(R[2, 1], R[2, 2])
    else:  # gimbal lock: put everything in A
        a = math.atan2(-R[0, 1], R[1, 1])
        c = 0.0
    return math.degrees(a), math.degrees(b), math.degrees(c)


_ATTR = re.compile(r'(\w+)="([^"]*)"')


def _element(xml: str, tag: str) -> dict[str, float] | None:
    m = re.search(rf"<{tag}\b([^>]*)/?>", xml)
    if m is None:
        return None
    try:
        return {k: float(v) for k, v in _ATTR.findall(m.group(1))}
    except ValueError as exc:
        raise RsiError(f"malformed <{tag}> in RSI packet: {exc}") from None


def parse_rob(xml: str) -> tuple[dict[str, float], dict[str, float] | None, dict[str, float] | None, int]:
    """(RIst, FTS or None, FTSF or None, IPOC) of a controller packet."""
    ist = _element(xml, "RIst")
    m = re.search(r"<IPOC>\s*(\d+)\s*</IPOC>", xml)
    if ist is None or m is None or not {"X", "Y", "Z", "A", "B", "C"} <= set(ist):
        raise RsiError(f"not an RSI robot packet: {xml[:120]!r}")
    return ist, _element(xml, "FTS"), _element(xml, "FTSF"), int(m.group(1))


def parse_sen(xml: str) -> tuple[tuple[float, ...], int]:
    """(RKorr X..C, IPOC) of an answer to the controller."""
    k = _element(xml, "RKorr")
    m = re.search(r"<IPOC>\s*(\d+)\s*</IPOC>", xml)
    if k is None or m is None:
        raise RsiError(f"not an RSI sensor answer: {xml[:120]!r}")
    return tuple(k.get(c, 0.0) for c in ("X", "Y", "Z", "A", "B", "C")), int(m.group(1))


def _vec(d: dict[str, float] | None) -> np.ndarray | None:
    return None if d is None else np.array([d.get(k, 0.0) for k in ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")])


def format_sen(korr: tuple[float, ...], ipoc: int) -> bytes:
    x, y, z, a, b, c = korr
    return (f'<Sen Type="ImFree"><EStr>pegtube</EStr><RKorr X="{x:.4f}" Y="{y:.4f}" Z="{z:.4f}" '
            f'A="{a:.5f}" B="{b:.5f}" C="{c:.5f}"/><IPOC>{ipoc}</IPOC></Sen>').encode()


@dataclass(frozen=True)
class RsiConfig:
    """Adapter settings.

    Attributes:
        bind_host, bind_port: where the adapter listens for the controller's packets.
        period_s: the RSI cycle (0.012 for IPO mode, 0.004 for IPO_FAST).
        vertical_abc_deg: TCP orientation (A, B, C) with the peg hanging vertical.
        timeout_s: longest wait for a packet before :class:`RsiError`.
        max_step_mm, max_step_deg: largest correction change per cycle.
        filter_cutoff_hz: a 4th-order Butterworth the adapter runs on the F/T values it receives,
            when the controller sends no ``FTSF``. None (default) passes them through. At the packet
            rate the filter can only cut below the packet Nyquist frequency; the paper's 40 Hz filter
            belongs in the sensor's DAQ, upstream of RSI.
    """

    bind_host: str = "0.0.0.0"
    bind_port: int = 49152
    period_s: float = 0.012
    vertical_abc_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    timeout_s: float = 0.5
    max_step_mm: float = 0.5
    max_step_deg: float = 0.5
    filter_cutoff_hz: float | None = None


class RsiRobot:
    """A KUKA arm through RSI. Implements :class:`pegtube.control.Robot`.

    Construction binds the socket; :meth:`connect` waits for the first packet (start RSI in the
    KRL program, RSI_ON / ST_ON, before or just after). Use it as a context manager to close the
    socket.
    """

    def __init__(self, config: RsiConfig | None = None) -> None:
        self.cfg = cfg = config or RsiConfig()
        if not (0.0 < cfg.period_s < 1.0):
            raise PegtubeError(f"period_s={cfg.period_s!r}: allowed 0 < period < 1 s")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((cfg.bind_host, cfg.bind_port))
        self._sock.settimeout(cfg.timeout_s)
        self._R_vert = rot_from_abc(*cfg.vertical_abc_deg)
        self._peer: tuple[str, int] | None = None
        self._sos = None
        if cfg.filter_cutoff_hz is not None and cfg.filter_cutoff_hz < 0.5 / cfg.period_s:
            self._sos = butter(4, cfg.filter_cutoff_hz, fs=1.0 / cfg.period_s, output="sos")
            self._zi = np.zeros((self._sos.shape[0], 2, 6))
        self._connected = False

    def connect(self) -> RsiRobot:
        """Wait for the controller's first packet; the pose then is the correction origin."""
        self._receive()
        self._ipoc0 = self._ipoc
        self._start = np.array([self._ist[k] for k in ("X", "Y", "Z", "A", "B", "C")])
        self._korr = np.zeros(6)
        self._target = self._korr.copy()
        self._connected = True
        return self

    def __enter__(self) -> RsiRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        return self._sock.getsockname()

    # --- Robot protocol ----------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return self.cfg.period_s

    def time_s(self) -> float:
        return (self._ipoc - self._ipoc0) / 1000.0

    def read_pose(self) -> ToolPose:
        ist = self._ist
        R = rot_from_abc(ist["A"], ist["B"], ist["C"]) @ self._R_vert.T
        tilt, az = tool_from_rot(R)
        return ToolPose(ist["X"], ist["Y"], ist["Z"], tilt, az)

    def read_wrench(self, filtered: bool = True) -> Wrench:
        v = self._filt if filtered else self._raw
        return Wrench((float(v[0]), float(v[1]), float(v[2])), (float(v[3]), float(v[4]), float(v[5])))

    def command(self, pose: ToolPose) -> None:
        vals = (pose.x_mm, pose.y_mm, pose.z_mm, pose.tilt_deg, pose.azimuth_deg)
        if not all(math.isfinite(v) for v in vals):
            raise PegtubeError(f"non-finite set-point {pose}")
        a, b, c = abc_from_rot(rot_from_tool(pose.tilt_deg, pose.azimuth_deg) @ self._R_vert)
        target = np.array([pose.x_mm, pose.y_mm, pose.z_mm, a, b, c]) - self._start
        target[3:] = (target[3:] + 180.0) % 360.0 - 180.0
        self._target = target

    def cycle(self) -> None:
        """Answer the current packet with the (step-limited) correction, then wait for the next."""
        if not self._connected:
            raise RsiError("not connected: call connect() first")
        step = self._target - self._korr
        step[3:] = (step[3:] + 180.0) % 360.0 - 180.0
        lim = np.r_[[self.cfg.max_step_mm] * 3, [self.cfg.max_step_deg] * 3]
        self._korr = self._korr + np.clip(step, -lim, lim)
        self._reply()
        self._receive()

    def stop(self) -> None:
        """Hold: the correction stays where the robot is now."""
        self.command(self.read_pose())

    def close(self) -> None:
        self._sock.close()

    # --- internals ---------------------------------------------------------------------------
    def _reply(self) -> None:
        assert self._peer is not None
        self._sock.sendto(format_sen(tuple(self._korr), self._ipoc), self._peer)

    def _receive(self) -> None:
        try:
            data, peer = self._sock.recvfrom(65536)
        except TimeoutError:
            raise RsiError(f"no RSI packet within {self.cfg.timeout_s:g} s (is RSI running and sending "
                           f"to {self.address}?)") from None
        self._peer = peer
        ist, fts, ftsf, ipoc = parse_rob(data.decode("utf-8", "replace"))
        self._ist, self._ipoc = ist, ipoc
        raw = _vec(fts)
        raw = np.zeros(6) if raw is None else raw
        self._raw = raw
        filt = _vec(ftsf)
        if filt is not None:
            self._filt = filt
        elif self._sos is not None:
            v = raw
            for s in range(self._sos.shape[0]):
                b0, b1, b2, _a0, a1, a2 = self._sos[s]
                y = b0 * v + self._zi[s, 0]
                self._zi[s, 0] = b1 * v - a1 * y + self._zi[s, 1]
                self._zi[s, 1] = b2 * v - a2 * y
                v = y
            self._filt = v
        else:
            self._filt = raw
