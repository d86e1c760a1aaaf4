"""Episode logs in MCAP with ROS 2 message types, and a live view (Foxglove's WebSocket protocol).

:class:`EpisodeLog` is a :class:`~pegtube.control.record.Recorder`: the control loop hands it every
cycle and event; it packs each into a record for a writer process (:mod:`pegtube.logs.writer`),
which encodes the ROS 2 messages, writes the MCAP file and serves the live view. The loop never
waits on the writer: against a robot on its own clock a record the writer has no room for is
dropped and counted (``lossless=False``); a simulated robot waits for it (``lossless=True``). The
writer ignores SIGINT and SIGTERM and ends the file when the episode's process closes the pipe,
whatever way it ends, so an interrupted episode keeps its log up to its last cycle.

Channels (docs/logs.md): ``/pegtube/tcp_pose`` and ``/pegtube/target_pose``
(``geometry_msgs/PoseStamped``), ``/pegtube/wrench`` (raw, as read), ``/pegtube/wrench/compensated``
(filtered, minus the tare and the tool's weight: what the checks act on),
``/pegtube/wrench/compensated_raw``, ``/pegtube/wrench/tool`` (the compensated wrench in the tool
frame) (``geometry_msgs/WrenchStamped``), ``/tf`` (base_link → tcp → peg_rim, base_link →
tcp_target), ``/pegtube/profile`` (``geometry_msgs/PointStamped``), ``/pegtube/estimate/hole``
(``geometry_msgs/PoseStamped``), ``/pegtube/profile/azimuth`` and ``/pegtube/sim/true_force``
(``std_msgs/Float64``), and JSON in ``std_msgs/String`` on
``/pegtube/phase``, ``/pegtube/events``, ``/pegtube/estimate``, ``/pegtube/safety``,
``/pegtube/episode``. ROS units (m, rad); stamps are the robot's clock.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.util
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.control.robot import ToolPose
from pegtube.errors import PegtubeError
from pegtube.logs.records import (
    CYCLE,
    CYCLE_RECORD,
    HEADER,
    NOTE,
    NOTE_TOPICS,
    POSE,
    POSE_RECORD,
    PROFILE,
    PROFILE_RECORD,
)

#: how long the writer may take to start (open the file, start the view) or to finish it [s]
WRITER_TIMEOUT_S = 60.0
#: the pipe's buffer: about 3 s of cycles at 500 Hz
PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031

__all__ = ["EpisodeLog", "check_log_path", "logging_available"]


def logging_available() -> bool:
    """Whether the MCAP libraries are installed (the ``logs`` extra)."""
    return all(importlib.util.find_spec(m) is not None for m in ("mcap", "mcap_ros2"))


def check_log_path(path: str | Path, what: str = "--log") -> Path:
    """``path`` as an MCAP file that can be written.

    Raises:
        PegtubeError: for another suffix, a missing folder, or no MCAP libraries.
    """
    p = Path(path)
    if p.suffix != ".mcap":
        raise PegtubeError(f"{what} {str(path)!r}: allowed a file name ending in .mcap")
    if not p.parent.is_dir():
        raise PegtubeError(f"{what} {str(path)!r}: the folder {str(p.parent)!r} does not exist")
    if not logging_available():
        raise PegtubeError(f"{what} needs the MCAP libraries: pip install 'pegtube[logs]'")
    return p


class EpisodeLog:
    """An MCAP log of the episodes run while it is open (a :class:`~pegtube.control.record.Recorder`).

    Args:
        path: the ``.mcap`` file to write (replaced), or None (only the live view).
        peg_radius_mm: the peg's radius (the ``peg_rim`` frame: the lowest point of its rim).
        lossless: wait for the writer rather than drop a record (a simulated robot, whose clock
            waits for us); a real robot's loop never waits: records the writer has no room for
            are dropped and counted (:attr:`dropped`).
        view_port: also serve the channels live on 127.0.0.1 at this port (Foxglove's WebSocket
            protocol), or None.
        base_frame, tool_frame: the frame names (the ROS 2 link's).

    Raises:
        PegtubeError: if the file cannot be written, the libraries are missing, or the view's
            port is taken (before anything moves).
    """

    def __init__(self, path: str | Path | None, peg_radius_mm: float, *, lossless: bool = True,
                 view_port: int | None = None, base_frame: str = "base_link",
                 tool_frame: str = "tcp") -> None:
        if path is None and view_port is None:
            raise PegtubeError("an episode log needs a file, a live view or both")
        self.path = check_log_path(path) if path is not None else None
        self.lossless = lossless
        self.dropped = 0
        #: what was written (set by :meth:`close`)
        self.summary: str | None = None
        self._pending = b""
        self._truth: Callable[[], float] | None = None
        self._failed: str | None = None
        cmd = [sys.executable, "-m", "pegtube.logs.writer", str(self.path or ""), "--peg-radius-mm",
               repr(float(peg_radius_mm)), "--base-frame", base_frame, "--tool-frame", tool_frame]
        if view_port is not None:
            cmd += ["--view-port", str(int(view_port))]
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=False)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._fd = self._proc.stdin.fileno()
        with contextlib.suppress(OSError):  # the system's maximum may be smaller
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, PIPE_BYTES)
        line = _read_line(self._proc, WRITER_TIMEOUT_S)
        if line != "ready":
            self._proc.kill()
            self._proc.wait()
            self._proc.stdin.close()
            self._proc.stdout.close()
            raise PegtubeError(line.removeprefix("error: ") or "the episode log's writer did not start")
        self.url = f"ws://127.0.0.1:{view_port}" if view_port is not None else None
        if not lossless:
            os.set_blocking(self._fd, False)

    # --- the recorder ------------------------------------------------------------------------------
    def cycle(self, t_s: float, measured: ToolPose, commanded: ToolPose, raw: np.ndarray,
              filtered: np.ndarray, bias: np.ndarray, phase: str) -> None:
        truth = self._truth() if self._truth is not None else math.nan
        self._send(CYCLE, CYCLE_RECORD.pack(t_s, *_pose(measured), *_pose(commanded), *raw.tolist(),
                                            *filtered.tolist(), *bias.tolist(), truth))

    def pose_only(self, t_s: float, measured: ToolPose, commanded: ToolPose) -> None:
        self._send(POSE, POSE_RECORD.pack(t_s, *_pose(measured), *_pose(commanded)))

    def profile(self, t_s: float, azimuth_deg: float, depth_mm: float) -> None:
        self._send(PROFILE, PROFILE_RECORD.pack(t_s, azimuth_deg, depth_mm))

    def note(self, topic: str, t_s: float, data: dict[str, Any]) -> None:
        body = json.dumps(_finite({"t_s": t_s, **data}), default=_json_default, allow_nan=False)
        self._send(NOTE, bytes([NOTE_TOPICS.index(topic)]) + body.encode())

    def simulated(self, true_force_n: Callable[[], float]) -> None:
        self._truth = true_force_n

    # --- the pipe ----------------------------------------------------------------------------------
    def _send(self, kind: int, payload: bytes) -> None:
        if self._failed is not None:
            return
        buf = HEADER.pack(kind, len(payload)) + payload
        try:
            if self.lossless:
                _write_all(self._fd, buf)
                return
            if self._pending:
                self._pending = self._pending[_write_some(self._fd, self._pending):]
            if self._pending:  # the writer is behind: this record is dropped
                self.dropped += 1
                return
            n = _write_some(self._fd, buf)
            if n == 0:
                self.dropped += 1
            else:
                self._pending = buf[n:]  # the rest goes first, next time
        except BrokenPipeError:
            self._failed = "the log writer stopped"

    def close(self) -> str:
        """Finish the file (waits for the writer); what was written.

        Raises:
            PegtubeError: if the writer failed.
        """
        if self.summary is not None:
            return self.summary
        if self._proc.poll() is None and self._failed is None:
            if self.dropped:
                self.note("log", math.nan, {"dropped_records": self.dropped})
            os.set_blocking(self._fd, True)
            with contextlib.suppress(BrokenPipeError):
                _write_all(self._fd, self._pending)
        with contextlib.suppress(BrokenPipeError):
            self._proc.stdin.close()  # type: ignore[union-attr]
        try:
            self._proc.wait(WRITER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        last = _read_line(self._proc, 1.0)
        self._proc.stdout.close()  # type: ignore[union-attr]
        if self._proc.returncode != 0 or self._failed is not None:
            raise PegtubeError(f"the episode log is incomplete: {last or self._failed}")
        behind = f"; {self.dropped} records dropped: the writer fell behind" if self.dropped else ""
        self.summary = last + behind
        return self.summary

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.close()
        except PegtubeError:
            if exc[0] is None:
                raise


def _pose(p: ToolPose) -> tuple[float, float, float, float, float]:
    return (p.x_mm, p.y_mm, p.z_mm, p.tilt_deg, p.azimuth_deg)


def _finite(v: Any) -> Any:
    """``v`` with every non-finite float as None (JSON has no nan)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    return v


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic | np.ndarray):
        return _finite(v.tolist())
    raise TypeError(f"{type(v).__name__} is not JSON")


def _write_all(fd: int, buf: bytes) -> None:
    view = memoryview(buf)
    while view:
        view = view[os.write(fd, view):]


def _write_some(fd: int, buf: bytes) -> int:
    try:
        return os.write(fd, buf)
    except BlockingIOError:
        return 0


def _read_line(proc: subprocess.Popen[bytes], timeout_s: float) -> str:
    """The writer's next status line ('' at its end or after ``timeout_s``)."""
    import select

    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    if not ready:
        return ""
    return proc.stdout.readline().decode(errors="replace").strip()
