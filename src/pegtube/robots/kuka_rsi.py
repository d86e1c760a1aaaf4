"""KUKA RobotSensorInterface (RSI) adapter: the :class:`pegtube.control.Robot` protocol over UDP.

The KUKA controller runs an RSI context with an ETHERNET object. Every interpolation cycle (12 ms
in IPO mode, 4 ms in IPO_FAST) it sends an XML datagram with the actual TCP pose, and it expects
an answer that echoes the packet's IPOC within the cycle; late or invalid answers are counted
(``<Delay>``) and past the ETHERNET object's Timeout budget RSI breaks off::

    controller -> pegtube:  <Rob Type="KUKA"><RIst X=".." Y=".." Z=".." A=".." B=".." C=".."/>
                            <FTS Fx=".." Fy=".." Fz=".." Tx=".." Ty=".." Tz=".."/>   (F/T on the KRC)
                            <PosCorrMon X=".." .. C=".."/>    (the correction in use; see below)
                            <Delay D="0"/><IPOC>4208453</IPOC></Rob>
    pegtube -> controller:  <Sen Type="PEGTUBE"><EStr>pegtube</EStr>
                            <RKorr X=".." Y=".." Z=".." A=".." B=".." C=".."/><Stop>0</Stop>
                            <IPOC>4208453</IPOC></Sen>

Correction modes (``RsiConfig.mode``), chosen in KRL by ``RSI_ON(#ABSOLUTE)`` or
``RSI_ON(#RELATIVE)``; the two must match. In absolute mode RKorr is the correction from the pose
at RSI_ON, in relative mode it is added to the set-point every cycle. Sending absolute corrections
to a controller in relative mode sums them up every cycle: the adapter watches the measured pose
against its own model of the set-point and stops within a few cycles (docs/robots.md, "Correction
mode", says how far it ran without that check). The orientation part is applied by adding A, B, C
to the pose's A, B, C (``orientation_rule = "euler-add"``), the rule RSIPI's controller emulator
implements; see docs/robots.md for the source and the first-run check.

What the adapter never does: send a step larger than its ``limits`` allow
(:class:`pegtube.robots.guard.GuardLimits`: per cycle, in speed over the period, in tilt, and the
box around the start pose); answer anyone but the controller it pinned; turn a
missing or non-finite value into a number; process an old packet when a newer one is queued.
Malformed, oversized, foreign and stale datagrams are dropped and counted; ``max_bad_packets`` in
a row is an error, as is a ``<Delay>`` that grows past ``delay_stop`` (before the controller's own
budget breaks RSI off). That error is raised once: the link still works, and the retract that
follows is answered on time with what is left of the controller's budget. Every wait has a
deadline.

The time base: the adapter measures the packet period at :meth:`RsiRobot.connect` and refuses to
move if it differs from ``period_s`` by more than ``period_tolerance``. It learns IPOC's step per
packet (a millisecond time stamp advances by the period in ms; a counter by 1) and gives robot
time as packets x ``period_s``.

Units and frames: KUKA speaks mm and degrees, with A, B, C the Z-Y'-X'' Euler angles, in BASE.
So does the protocol, and no unit conversion is needed.
"""

from __future__ import annotations

import math
import select
import socket
import time
from dataclasses import dataclass, field
from typing import Any

import defusedxml.ElementTree as SafeET
import numpy as np

from pegtube.config_schema import EMPTY_IS_NONE, from_mapping
from pegtube.control.robot import RobotError, ToolPose, Wrench, rot_from_tool, tool_from_rot
from pegtube.errors import PegtubeError, check_choice, check_number
from pegtube.robots.guard import (
    LIMITS_MOVED,
    GuardedLink,
    GuardLimits,
    LinkGuard,
    check_limits,
    wait_readable,
)

AXES = ("X", "Y", "Z", "A", "B", "C")
FT_KEYS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")


class RsiError(RobotError):
    """The RSI link failed (timeout, hostile or malformed packets, a runaway, a misconfiguration)."""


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


def wrap180(v: np.ndarray) -> np.ndarray:
    """Angles into (-180, 180]."""
    return -((-np.asarray(v, float) + 180.0) % 360.0 - 180.0)


# --- packets ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobPacket:
    """One controller datagram, parsed and checked.

    Attributes:
        ipoc: the controller's time stamp, echoed in the answer.
        pose: RIst (X, Y, Z [mm], A, B, C [deg]), shape (6,).
        ft, ft_filtered: the F/T elements if present (Fx..Tz), shape (6,), else None.
        correction: the correction in use (``PosCorrMon``), shape (6,), else None.
        delay: ``<Delay D=..>``: the controller's count of late packets, or None.
    """

    ipoc: int
    pose: np.ndarray
    ft: np.ndarray | None
    ft_filtered: np.ndarray | None
    correction: np.ndarray | None
    delay: int | None


def _vector(el: Any, keys: tuple[str, ...], tag: str) -> np.ndarray:
    try:
        v = np.array([float(el.attrib[k]) for k in keys])
    except KeyError as exc:
        raise RsiError(f"<{tag}> lacks the attribute {exc.args[0]}") from None
    except ValueError as exc:
        raise RsiError(f"<{tag}> has a value that is not a number ({exc})") from None
    if not np.all(np.isfinite(v)):
        raise RsiError(f"<{tag}> carries a non-finite value: {np.array2string(v, precision=3)}")
    return v


def parse_rob(data: bytes | str, force_tag: str | None = "FTS", force_filtered_tag: str | None = "FTSF",
              correction_tag: str | None = "PosCorrMon", max_bytes: int = 16384) -> RobPacket:
    """Parse a controller datagram with a hardened XML parser (no DTD, no entities, size cap).

    Raises:
        RsiError: on anything that is not a complete, finite RSI robot packet.
    """
    raw = data.encode() if isinstance(data, str) else data
    if len(raw) > max_bytes:
        raise RsiError(f"RSI packet of {len(raw)} bytes exceeds the {max_bytes}-byte cap")
    try:
        root = SafeET.fromstring(raw, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except Exception as exc:  # ParseError, DTDForbidden, EntitiesForbidden, ...
        raise RsiError(f"malformed RSI packet ({type(exc).__name__}: {exc})") from None
    if root.tag != "Rob":
        raise RsiError(f"not an RSI robot packet: root <{root.tag}>")
    ist = root.find("RIst")
    ipoc_el = root.find("IPOC")
    if ist is None or ipoc_el is None:
        raise RsiError("not an RSI robot packet: <RIst> or <IPOC> is missing")
    try:
        ipoc = int((ipoc_el.text or "").strip())
    except ValueError:
        raise RsiError(f"<IPOC> is not an integer: {ipoc_el.text!r}") from None
    pose = _vector(ist, AXES, "RIst")

    def opt(tag: str | None, keys: tuple[str, ...]) -> np.ndarray | None:
        if tag is None:
            return None
        el = root.find(tag)
        return None if el is None else _vector(el, keys, tag)

    delay = None
    d_el = root.find("Delay")
    if d_el is not None:
        try:
            delay = int(float(d_el.attrib.get("D", (d_el.text or "0").strip() or "0")))
        except ValueError:
            raise RsiError(f"<Delay> is not a number: {d_el.attrib!r}") from None
    return RobPacket(ipoc, pose, opt(force_tag, FT_KEYS), opt(force_filtered_tag, FT_KEYS),
                     opt(correction_tag, AXES), delay)


def format_sen(korr: np.ndarray | tuple[float, ...], ipoc: int, sentype: str, stop_tag: str | None = None,
               stop: bool = False) -> bytes:
    """The answer datagram: RKorr (X..C), the stop flag if configured, the echoed IPOC."""
    x, y, z, a, b, c = (float(v) for v in korr)
    stop_el = f"<{stop_tag}>{int(stop)}</{stop_tag}>" if stop_tag else ""
    return (f'<Sen Type="{sentype}"><EStr>pegtube</EStr><RKorr X="{x:.4f}" Y="{y:.4f}" Z="{z:.4f}" '
            f'A="{a:.5f}" B="{b:.5f}" C="{c:.5f}"/>{stop_el}<IPOC>{ipoc}</IPOC></Sen>').encode()


def parse_sen(data: bytes | str, max_bytes: int = 16384) -> tuple[np.ndarray, int, str, bool]:
    """(RKorr X..C, IPOC, Sen Type, stop flag) of an answer (for the controller-side peer)."""
    raw = data.encode() if isinstance(data, str) else data
    if len(raw) > max_bytes:
        raise RsiError(f"RSI answer of {len(raw)} bytes exceeds the cap")
    try:
        root = SafeET.fromstring(raw, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except Exception as exc:
        raise RsiError(f"malformed RSI answer ({type(exc).__name__})") from None
    k, ipoc_el = root.find("RKorr"), root.find("IPOC")
    if root.tag != "Sen" or k is None or ipoc_el is None:
        raise RsiError("not an RSI sensor answer")
    try:
        ipoc = int((ipoc_el.text or "").strip())
    except ValueError:
        raise RsiError("answer <IPOC> is not an integer") from None
    stop_el = root.find("Stop")
    stop = stop_el is not None and (stop_el.text or "0").strip() not in ("0", "")
    return _vector(k, AXES, "RKorr"), ipoc, root.attrib.get("Type", ""), stop


# --- configuration ---------------------------------------------------------------------------
@dataclass(frozen=True)
class RsiConfig:
    """Adapter settings. Lengths mm, angles deg, times s.

    Attributes:
        bind_host, bind_port: where the adapter listens: this PC's address on the robot network
            (the ETHERNET object's IP_NUMBER and PORT). 127.0.0.1 by default, never 0.0.0.0 by
            accident.
        controller_host: accept packets only from this address. None pins the first sender seen
            at :meth:`RsiRobot.connect`; packets from anyone else are dropped, never answered.
        mode: ``"absolute"`` or ``"relative"``: must match ``RSI_ON(#ABSOLUTE)`` / ``(#RELATIVE)``.
        sentype: the ``<Sen Type>``: must equal the controller's SENTYPE, or every answer is
            rejected and RSI breaks off. The default is what ``pegtube robot-files`` writes.
        period_s: the RSI cycle (0.012 for IPO mode, 0.004 for IPO_FAST), checked at connect.
        period_tolerance: relative deviation of the measured period allowed at connect.
        vertical_abc_deg: TCP orientation (A, B, C) with the peg hanging vertical (default: a tool
            pointing down, its z axis along the base's -z).
        timeout_s: longest wait for the next packet.
        connect_timeout_s: longest wait for the first packets at connect.
        connect_packets: packets observed (and answered with a hold) before the first move.
        limits: what the correction may do per cycle, the tilt, the box around the start pose,
            and how closely the measured pose must follow (:class:`GuardLimits`): a mode
            mismatch or corrections not applied stop the link within a few cycles.
        force_tag, force_filtered_tag: the F/T elements (None: the F/T comes from elsewhere,
            an external sensor). With ``force_tag`` set, a packet without it is an error.
        correction_tag: the element with the correction in use (POSCORRMON). In absolute mode
            the adapter starts from it, so a restart while RSI still holds a correction does not
            jump the robot back; without it the adapter assumes RSI was switched on fresh.
        stop_tag: the BOOL the KRL waits on to end RSI_MOVECORR cleanly (sent 1 on close).
        max_bad_packets: malformed, oversized or stale packets in a row before the link gives up.
        max_packet_bytes: larger datagrams are dropped unparsed.
        delay_warn, delay_stop: growth of the controller's ``<Delay>`` since connect at which the
            adapter warns, and at which it stops (keep it below the ETHERNET Timeout).
        orientation_rule: how the controller applies A, B, C of RKorr (see the module doc).
    """

    bind_host: str = "127.0.0.1"
    bind_port: int = 49152
    controller_host: str | None = field(default=None, metadata=EMPTY_IS_NONE)
    mode: str = "absolute"
    sentype: str = "PEGTUBE"
    period_s: float = 0.012
    period_tolerance: float = 0.25
    vertical_abc_deg: tuple[float, float, float] = (0.0, 180.0, 0.0)
    timeout_s: float = 0.5
    connect_timeout_s: float = 10.0
    connect_packets: int = 25
    limits: GuardLimits = field(default_factory=GuardLimits)
    force_tag: str | None = field(default="FTS", metadata=EMPTY_IS_NONE)
    force_filtered_tag: str | None = field(default="FTSF", metadata=EMPTY_IS_NONE)
    correction_tag: str | None = field(default="PosCorrMon", metadata=EMPTY_IS_NONE)
    stop_tag: str | None = field(default="Stop", metadata=EMPTY_IS_NONE)
    max_bad_packets: int = 10
    max_packet_bytes: int = 16384
    delay_warn: int = 3
    delay_stop: int = 30
    orientation_rule: str = "euler-add"

    def __post_init__(self) -> None:
        if not isinstance(self.bind_host, str) or not self.bind_host:
            raise PegtubeError(f"bind_host={self.bind_host!r}: an IP address is required")
        check_number("bind_port", self.bind_port, lo=0, hi=65535, integer=True)
        check_choice("mode", self.mode, ("absolute", "relative"))
        check_choice("orientation_rule", self.orientation_rule, ("euler-add",))
        if not (isinstance(self.sentype, str) and self.sentype.isidentifier()):
            raise PegtubeError(f"sentype={self.sentype!r}: the controller's SENTYPE (letters, digits, _)")
        check_number("period_s", self.period_s, lo=0.001, hi=0.1)
        check_number("period_tolerance", self.period_tolerance, lo=0.0, hi=1.0, lo_open=True)
        for name in ("timeout_s", "connect_timeout_s"):
            check_number(name, getattr(self, name), lo=0.0, lo_open=True, hi=1e4)
        for name in ("connect_packets", "max_bad_packets", "max_packet_bytes", "delay_warn", "delay_stop"):
            check_number(name, getattr(self, name), lo=1, hi=10**7, integer=True)
        check_limits(self.limits)
        if len(self.vertical_abc_deg) != 3:
            raise PegtubeError(f"vertical_abc_deg={self.vertical_abc_deg!r}: three angles A B C [deg]")
        for v in self.vertical_abc_deg:
            check_number("vertical_abc_deg", v, lo=-360.0, hi=360.0)
        for name in ("force_tag", "force_filtered_tag", "correction_tag", "stop_tag"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, str) and v.isidentifier()):
                raise PegtubeError(f"{name}={v!r}: an XML element name or none")

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "robot") -> RsiConfig:
        """From a cell file's ``[robot]`` table (see :func:`pegtube.config_schema.from_mapping`)."""
        return from_mapping(cls, data, where, moved=LIMITS_MOVED)


@dataclass
class LinkStats:
    """What the link dropped and saw: for the log, the check command and the tests."""

    packets: int = 0
    foreign: int = 0
    malformed: int = 0
    oversized: int = 0
    stale: int = 0
    skipped: int = 0
    late_answers: int = 0  # answers the controller did not take in time (its <Delay> grew)
    delay_start: int | None = None
    delay_now: int | None = None
    period_measured_s: float = math.nan
    ipoc_step: int = 0
    warnings: list[str] = field(default_factory=list)


# --- the adapter -----------------------------------------------------------------------------
class RsiRobot(GuardedLink):
    """A KUKA arm through RSI. Implements :class:`pegtube.control.Robot`.

    The life cycle of every link (:class:`pegtube.robots.RtdeRobot`, :class:`pegtube.robots.Ros2Robot`
    too): construction configures, :meth:`connect` does the handshake and returns the robot,
    :meth:`close` (or leaving the ``with`` block) ends it. RSI's construction also loads
    everything an episode runs for the first time (a few seconds,
    :func:`pegtube.control.warmup.prepare_process`) and then binds the socket, because a KRC counts
    every answer that misses its cycle from its first packet on and starts sending as soon as the
    KRL program switches RSI on: start the program after construction. :meth:`connect` waits for
    the controller's packets, pins the sender, checks the period and the F/T channel, and holds.
    """

    def __init__(self, config: RsiConfig | None = None, *, simulated_time: bool = False) -> None:
        self.cfg = cfg = config or RsiConfig()
        #: True against a lock-step peer whose clock waits for the answers (a dry run)
        self.simulated_time = simulated_time
        if not simulated_time:  # a KRC counts every answer that misses its cycle from the first packet
            from pegtube.control.warmup import prepare_process

            prepare_process()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((cfg.bind_host, cfg.bind_port))
        except OSError as exc:
            self._sock.close()
            raise RsiError(f"cannot listen on {cfg.bind_host}:{cfg.bind_port}: {exc.strerror}") from None
        self._R_vert = rot_from_abc(*cfg.vertical_abc_deg)
        self._peer: tuple[str, int] | None = None
        self._pkt: RobPacket | None = None
        self._connected = False
        self._closed = False
        self._bad_run = 0
        self._delay_tripped = False
        self._last_arrival = time.monotonic()
        self.stats = LinkStats()
        self.log: list[str] = []

    # --- lifecycle -------------------------------------------------------------------------------
    def connect(self) -> RsiRobot:
        """Pin the controller, answer ``connect_packets`` with a hold, check the period and F/T.

        Returns:
            the robot, connected.

        Raises:
            RsiError: no packets in time, the wrong period, a missing F/T channel (the link is
                then closed), or a link already connected or closed.
        """
        if self._connected or self._closed:
            raise RsiError("the RSI link is " + ("closed" if self._closed else "already connected"))
        try:
            return self._connect()
        except BaseException:
            self.close()
            raise

    def _connect(self) -> RsiRobot:
        cfg = self.cfg
        deadline = time.monotonic() + cfg.connect_timeout_s
        first = self._await(deadline, f"no RSI packet within {cfg.connect_timeout_s:g} s: is RSI running "
                                      f"and sending to {self.address[0]}:{self.address[1]}?")
        if cfg.force_tag is not None and first.ft is None:
            raise RsiError(f"the controller sends no <{cfg.force_tag}> element: configure the F/T channels "
                           "in the RSI context (or set force_tag = none and use an external sensor)")
        self._pkt = first
        self._ipoc0 = first.ipoc
        self.stats.delay_start = first.delay
        start = first.pose.copy()
        # the correction the controller holds now: in absolute mode, continue from it
        held = first.correction if (cfg.mode == "absolute" and first.correction is not None) else np.zeros(6)
        if cfg.mode == "absolute" and first.correction is None:
            self._warn(f"no <{cfg.correction_tag}> in the packets: assuming RSI was switched on fresh "
                       "(a correction still held by the controller would be undone in one cycle)")
        self._ref = start - held  # the pose at RSI_ON (absolute mode)
        self._korr = held.copy()
        self._set = start.copy()  # the modelled set-point (X..C), what the robot is asked to hold
        self._start = start
        self._target = start.copy()
        arrivals, ipocs = [time.monotonic()], [first.ipoc]
        self._connected = True
        for _ in range(cfg.connect_packets):
            self._reply(np.zeros(6) if cfg.mode == "relative" else self._korr)
            pkt = self._await(deadline, "the controller stopped sending during connect")
            self._pkt = pkt
            arrivals.append(time.monotonic())
            ipocs.append(pkt.ipoc)
        period = float(np.median(np.diff(arrivals)))
        self.stats.period_measured_s = period
        self.stats.ipoc_step = max(1, int(np.median(np.diff(ipocs))))
        if abs(period - cfg.period_s) > cfg.period_tolerance * cfg.period_s:
            raise RsiError(f"the controller sends every {1e3 * period:.1f} ms, configured period_s = "
                           f"{1e3 * cfg.period_s:.1f} ms: every speed would be off by "
                           f"x{cfg.period_s / period:.2f} (IPO is 12 ms, IPO_FAST 4 ms)")
        self._guard = LinkGuard(self._pose_of(start), cfg.limits, cfg.period_s, RsiError,
                                f"with RSI check that mode = {cfg.mode!r} matches RSI_ON(#{cfg.mode.upper()})"
                                " in the KRL program")
        return self

    def __enter__(self) -> RsiRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        return self._sock.getsockname()

    def close(self) -> None:
        """Answer a current packet with the stop flag (a clean end of RSI_MOVECORR), close the socket.

        The controller takes an answer only within its packet's cycle, so the stop goes to the next
        packet (waited for up to three periods), or, if none comes, to the last one.
        """
        if self._closed:
            return
        try:
            if self._connected and self._pkt is not None and self._peer is not None:
                try:
                    self._pkt = self._await(time.monotonic() + 3 * self.cfg.period_s, "no packet to stop")
                except RsiError:
                    pass
                hold = np.zeros(6) if self.cfg.mode == "relative" else self._korr
                self._sock.sendto(format_sen(hold, self._pkt.ipoc, self.cfg.sentype, self.cfg.stop_tag, True),
                                  self._peer)
        except OSError:
            pass
        self._closed = True
        self._sock.close()

    # --- Robot protocol --------------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return self.cfg.period_s

    def time_s(self) -> float:
        self._need()
        assert self._pkt is not None
        return (self._pkt.ipoc - self._ipoc0) / self.stats.ipoc_step * self.cfg.period_s

    def read_pose(self) -> ToolPose:
        self._need()
        assert self._pkt is not None
        return self._pose_of(self._pkt.pose)

    def read_wrench(self, filtered: bool = True) -> Wrench:
        self._need()
        assert self._pkt is not None
        v = self._pkt.ft_filtered if (filtered and self._pkt.ft_filtered is not None) else self._pkt.ft
        if v is None:
            raise RsiError("no F/T on this link (force_tag = none): read the force from the external sensor")
        return Wrench.from_array(v)

    def command(self, pose: ToolPose) -> None:
        """Set the target; it is approached within the step, speed, tilt and workspace limits."""
        self._need()
        self._guard.check_target(pose)
        self._target = self._xyzabc(pose)

    def cycle(self) -> None:
        """Answer the current packet with the next (limited) correction, then take the newest packet."""
        self._need()
        assert self._pkt is not None
        cfg = self.cfg
        nxt = self._guard.next_setpoint(self._pose_of(self._set), self._pose_of(self._target))
        new_set = self._xyzabc(nxt)
        held_set, held_korr = self._set, self._korr
        if cfg.mode == "absolute":
            self._korr = self._korr_for(new_set)
            out = self._korr
        else:
            out = np.r_[new_set[:3] - self._set[:3], wrap180(new_set[3:] - self._set[3:])]
        self._set = new_set
        answered = self._pkt
        before = self._pose_of(answered.pose)
        self._reply(out)
        self._pkt = self._await(time.monotonic() + cfg.timeout_s,
                                f"no RSI packet within {cfg.timeout_s:g} s: the controller stopped (RSI "
                                "broke off, an E-stop, or the program ended)")
        if not self._answer_applied(answered, self._pkt):
            # the answer missed its cycle: the controller held the last correction (absolute) or
            # applied nothing (relative), so the set-point is still the one before it; the same
            # step goes out again next cycle
            self._set, self._korr = held_set, held_korr
            self.stats.late_answers += 1
        self._check_delay()
        self._guard.measured(before, self._pose_of(self._pkt.pose))

    def _answer_applied(self, answered: RobPacket, now: RobPacket) -> bool:
        """Whether the controller took the answer to ``answered``, from its ``<Delay>`` count in
        ``now``: the count grows by one for every cycle without a valid answer in time, so if it
        grew by more than the packets skipped in between, the answer was one of them. Without a
        ``<Delay>`` element it cannot be told, and is taken as applied."""
        if answered.delay is None or now.delay is None:
            return True
        skipped = max(0, (now.ipoc - answered.ipoc) // max(1, self.stats.ipoc_step) - 1)
        return now.delay - answered.delay <= skipped

    def stop(self) -> None:
        """Hold: the target becomes the modelled set-point (no further motion)."""
        if self._connected:
            self._target = self._set.copy()

    # --- internals ---------------------------------------------------------------------------------
    def _need(self) -> None:
        if not self._connected:
            raise RsiError("not connected: call connect() first")
        if self._closed:
            raise RsiError("the RSI link is closed")

    def _warn(self, msg: str) -> None:
        self.stats.warnings.append(msg)
        self.log.append(msg)

    def _pose_of(self, x: np.ndarray) -> ToolPose:
        R = rot_from_abc(x[3], x[4], x[5]) @ self._R_vert.T
        tilt, az = tool_from_rot(R)
        return ToolPose(float(x[0]), float(x[1]), float(x[2]), tilt, az)

    def _xyzabc(self, p: ToolPose) -> np.ndarray:
        a, b, c = abc_from_rot(rot_from_tool(p.tilt_deg, p.azimuth_deg) @ self._R_vert)
        x = np.array([p.x_mm, p.y_mm, p.z_mm, a, b, c])
        # the same Euler branch as the current set-point, so the differences stay small
        ref = getattr(self, "_set", None)
        if ref is not None:
            x[3:] = ref[3:] + wrap180(x[3:] - ref[3:])
        return x

    def _korr_for(self, x: np.ndarray) -> np.ndarray:
        k = x - self._ref
        k[3:] = wrap180(k[3:])
        return k

    def _reply(self, korr: np.ndarray) -> None:
        assert self._pkt is not None and self._peer is not None
        self._sock.sendto(format_sen(korr, self._pkt.ipoc, self.cfg.sentype, self.cfg.stop_tag), self._peer)

    def _check_delay(self) -> None:
        pkt = self._pkt
        if pkt is None or pkt.delay is None or self.stats.delay_start is None:
            return
        self.stats.delay_now = pkt.delay
        grown = pkt.delay - self.stats.delay_start
        if grown >= self.cfg.delay_stop and not self._delay_tripped:
            # once: the link still works, and the controller's own budget (its ETHERNET Timeout) is
            # left for the retract that follows; a second raise would make every retract cycle fail
            self._delay_tripped = True
            raise RsiError(f"the controller counted {grown} late or rejected answers since connect "
                           "(<Delay>): stopping before RSI breaks off; check sentype, the network and the "
                           "PC's load")
        if grown >= self.cfg.delay_warn and len(self.stats.warnings) < 100:
            if not any(w.startswith("<Delay>") for w in self.stats.warnings):
                self._warn(f"<Delay> grew by {grown} since connect: answers are late or rejected")

    def _await(self, deadline: float, why: str) -> RobPacket:
        """The newest valid packet from the pinned controller, queued ones drained (deadline-bound)."""
        cfg = self.cfg
        newest: RobPacket | None = None
        newest_addr: tuple[str, int] | None = None
        drained = 0
        while True:
            now = time.monotonic()
            if newest is None and now > deadline:
                raise RsiError(why)  # a flood of foreign or bad datagrams cannot hold us past it
            if newest is not None and drained > 1000:
                break
            if newest is not None:
                ready = bool(select.select([self._sock], [], [], 0.0)[0])
            else:
                due = self._last_arrival + cfg.period_s if self._connected else None
                ready = wait_readable(self._sock, deadline, due)
            if not ready:
                if newest is not None:
                    break
                raise RsiError(why)
            drained += 1
            data, addr = self._sock.recvfrom(cfg.max_packet_bytes + 1)
            if not self._from_controller(addr):
                self.stats.foreign += 1
                continue
            if len(data) > cfg.max_packet_bytes:
                self.stats.oversized += 1
                self._bad(f"a {len(data)}+ byte datagram")
                continue
            try:
                pkt = parse_rob(data, cfg.force_tag, cfg.force_filtered_tag, cfg.correction_tag,
                                cfg.max_packet_bytes)
            except RsiError as exc:
                if "non-finite" in str(exc):
                    raise  # a NaN pose or force is a fault of the controller's data, not noise
                self.stats.malformed += 1
                self._bad(str(exc))
                continue
            if cfg.force_tag is not None and pkt.ft is None and self._connected:
                raise RsiError(f"a packet without <{cfg.force_tag}>: the F/T channel is missing")
            last = self._pkt.ipoc if (self._pkt is not None and self._connected) else None
            if (last is not None and pkt.ipoc <= last) or (newest is not None and pkt.ipoc <= newest.ipoc):
                self.stats.stale += 1
                self._bad(f"a stale packet (IPOC {pkt.ipoc})")
                continue
            if newest is not None:
                self.stats.skipped += 1
            newest, newest_addr = pkt, addr
            self._bad_run = 0
        if self._peer is None:
            self._peer = newest_addr
        self.stats.packets += 1
        self._last_arrival = time.monotonic()
        return newest

    def _from_controller(self, addr: tuple[str, int]) -> bool:
        if self._peer is not None:
            return addr == self._peer
        return self.cfg.controller_host is None or addr[0] == self.cfg.controller_host

    def _bad(self, what: str) -> None:
        self._bad_run += 1
        if self._bad_run > self.cfg.max_bad_packets:
            raise RsiError(f"{self._bad_run} bad packets in a row from the controller (the last: {what})")
