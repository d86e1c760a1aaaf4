"""The log writer process: records from the control loop on stdin, ROS 2 messages to MCAP.

Started by :class:`pegtube.logs.EpisodeLog`; not a user command. Prints ``ready`` once the file
is open (and the live view serves), ``error: ...`` if not, and at the end what it wrote. It
ignores SIGINT and SIGTERM: it ends the file when the pipe closes, however the episode ended.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any, BinaryIO

import numpy as np

from pegtube.control.robot import rot_from_tool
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
from pegtube.logs.ros_types import msgdef

#: topic: message type
TOPICS = {
    "/pegtube/tcp_pose": "geometry_msgs/msg/PoseStamped",
    "/pegtube/target_pose": "geometry_msgs/msg/PoseStamped",
    "/pegtube/wrench": "geometry_msgs/msg/WrenchStamped",
    "/pegtube/wrench/compensated": "geometry_msgs/msg/WrenchStamped",
    "/pegtube/wrench/compensated_raw": "geometry_msgs/msg/WrenchStamped",
    "/pegtube/wrench/tool": "geometry_msgs/msg/WrenchStamped",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/pegtube/profile": "geometry_msgs/msg/PointStamped",
    "/pegtube/profile/azimuth": "std_msgs/msg/Float64",
    "/pegtube/estimate/hole": "geometry_msgs/msg/PoseStamped",
    "/pegtube/sim/true_force": "std_msgs/msg/Float64",
    **{f"/pegtube/{'events' if t == 'event' else t}": "std_msgs/msg/String" for t in NOTE_TOPICS},
}


def quaternion_xyzw(tilt_deg: float, azimuth_deg: float) -> tuple[float, float, float, float]:
    """The tool's orientation R = Rz(azimuth) Ry(tilt) Rz(-azimuth) (:mod:`pegtube.control.robot`)
    as a unit quaternion: the turn by the tilt about the horizontal axis Rz(azimuth) e_y."""
    h, a = math.radians(tilt_deg) / 2.0, math.radians(azimuth_deg)
    return (-math.sin(a) * math.sin(h), math.cos(a) * math.sin(h), 0.0, math.cos(h))


class _Out:
    """The MCAP file and, optionally, the live view: one encoding, both sinks."""

    def __init__(self, path: str, view_port: int | None) -> None:
        from mcap.writer import CompressionType, Writer
        from mcap_ros2._dynamic import serialize_dynamic

        # no file: the live view only (an MCAP stream to nowhere keeps one code path)
        self._file: BinaryIO = open(path, "wb") if path else open(os.devnull, "wb")
        self._mcap = Writer(self._file, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library="pegtube")
        self._encode: dict[str, Callable[[Any], bytes]] = {}
        self._channel: dict[str, int] = {}
        self._live: dict[str, Any] = {}
        self.count: dict[str, int] = {}
        self._server = None
        if view_port is not None:
            import foxglove

            self._server = foxglove.start_server(name="pegtube", host="127.0.0.1", port=view_port)
        for topic, typ in TOPICS.items():
            text = msgdef(typ)
            self._encode[topic] = serialize_dynamic(typ, text)[typ]
            schema = self._mcap.register_schema(typ, "ros2msg", text.encode())
            self._channel[topic] = self._mcap.register_channel(topic, "cdr", schema)
            if self._server is not None:
                import foxglove

                self._live[topic] = foxglove.Channel(
                    topic, schema=foxglove.Schema(name=typ, encoding="ros2msg", data=text.encode()),
                    message_encoding="cdr")

    def write(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        data = self._encode[topic](msg)
        self._mcap.add_message(self._channel[topic], log_time=t_ns, data=data, publish_time=t_ns,
                               sequence=self.count.get(topic, 0))
        self.count[topic] = self.count.get(topic, 0) + 1
        if self._live:
            self._live[topic].log(data, log_time=t_ns)

    def finish(self) -> None:
        self._mcap.finish()
        self._file.close()
        if self._server is not None:
            self._server.stop()


class Translator:
    """Records to messages (mm, deg → m, rad where ROS has a unit)."""

    def __init__(self, out: _Out, peg_radius_mm: float, base: str, tool: str) -> None:
        self.out, self.r_m, self.base, self.tool = out, peg_radius_mm / 1000.0, base, tool
        self.t_ns = 0

    def _stamp(self, t_s: float) -> dict[str, int]:
        if math.isfinite(t_s):
            self.t_ns = max(0, round(t_s * 1e9))
        return {"sec": self.t_ns // 1_000_000_000, "nanosec": self.t_ns % 1_000_000_000}

    def _header(self, frame: str) -> dict[str, Any]:
        return {"stamp": {"sec": self.t_ns // 1_000_000_000, "nanosec": self.t_ns % 1_000_000_000},
                "frame_id": frame}

    def _pose(self, p: tuple[float, ...]) -> dict[str, Any]:
        qx, qy, qz, qw = quaternion_xyzw(p[3], p[4])
        return {"position": {"x": p[0] / 1000, "y": p[1] / 1000, "z": p[2] / 1000},
                "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}

    def _tf(self, parent: str, child: str, pose: dict[str, Any]) -> dict[str, Any]:
        return {"header": self._header(parent), "child_frame_id": child,
                "transform": {"translation": pose["position"], "rotation": pose["orientation"]}}

    def _wrench(self, topic: str, w: np.ndarray, frame: str) -> None:
        self.out.write(topic, self.t_ns, {"header": self._header(frame), "wrench": {
            "force": {"x": float(w[0]), "y": float(w[1]), "z": float(w[2])},
            "torque": {"x": float(w[3]), "y": float(w[4]), "z": float(w[5])}}})

    def poses(self, meas: tuple[float, ...], cmd: tuple[float, ...]) -> None:
        m, c = self._pose(meas), self._pose(cmd)
        self.out.write("/pegtube/tcp_pose", self.t_ns, {"header": self._header(self.base), "pose": m})
        self.out.write("/pegtube/target_pose", self.t_ns, {"header": self._header(self.base), "pose": c})
        a = math.radians(meas[4])
        rim = {"position": {"x": self.r_m * math.cos(a), "y": self.r_m * math.sin(a), "z": 0.0},
               "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}  # the lowest rim point
        self.out.write("/tf", self.t_ns, {"transforms": [
            self._tf(self.base, self.tool, m), self._tf(self.tool, "peg_rim", rim),
            self._tf(self.base, f"{self.tool}_target", c)]})

    def cycle(self, v: tuple[float, ...]) -> None:
        self._stamp(v[0])
        meas, cmd = v[1:6], v[6:11]
        raw, filt, bias = np.array(v[11:17]), np.array(v[17:23]), np.array(v[23:29])
        self.poses(meas, cmd)
        comp = filt - bias
        self._wrench("/pegtube/wrench", raw, self.base)
        self._wrench("/pegtube/wrench/compensated", comp, self.base)
        self._wrench("/pegtube/wrench/compensated_raw", raw - bias, self.base)
        Rt = rot_from_tool(meas[3], meas[4]).T  # base to tool
        self._wrench("/pegtube/wrench/tool", np.concatenate([Rt @ comp[:3], Rt @ comp[3:]]), self.tool)
        if math.isfinite(v[29]):
            self.out.write("/pegtube/sim/true_force", self.t_ns, {"data": v[29]})

    def pose_only(self, v: tuple[float, ...]) -> None:
        self._stamp(v[0])
        self.poses(v[1:6], v[6:11])

    def profile(self, v: tuple[float, ...]) -> None:
        self._stamp(v[0])
        self.out.write("/pegtube/profile", self.t_ns, {"header": self._header("profile"), "point": {
            "x": math.radians(v[1]), "y": 0.0, "z": v[2] / 1000}})
        # the same azimuth alone: a plot's x on another topic than its y (Lichtblick 1.28 draws
        # nothing when both paths are on one topic; docs/logs.md)
        self.out.write("/pegtube/profile/azimuth", self.t_ns, {"data": math.radians(v[1])})

    def note(self, payload: bytes) -> None:
        topic = NOTE_TOPICS[payload[0]]
        text = payload[1:].decode()
        data = json.loads(text)
        if data.get("t_s") is not None:
            self._stamp(float(data["t_s"]))
        self.out.write(f"/pegtube/{'events' if topic == 'event' else topic}", self.t_ns, {"data": text})
        if topic == "estimate" and data.get("hole_xy_mm"):
            x, y = data["hole_xy_mm"]
            # a pose (the base's orientation): 3-D panels draw poses, not points
            self.out.write("/pegtube/estimate/hole", self.t_ns, {"header": self._header(self.base), "pose": {
                "position": {"x": x / 1000, "y": y / 1000, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}})


#: how long the writer sleeps when the pipe is empty [s]: it never waits in a read, so a record
#: the loop writes never wakes it (a wake-up costs the loop tens of microseconds); the pipe
#: holds seconds of records
POLL_S = 0.02


def records(fd: int) -> Iterator[tuple[int, bytes]]:
    """(kind, payload) of each whole record from the pipe ``fd`` until it closes."""
    os.set_blocking(fd, False)
    buf = bytearray()
    while True:
        try:
            chunk = os.read(fd, 1 << 20)
        except BlockingIOError:
            time.sleep(POLL_S)
            continue
        if not chunk:
            return  # closed: a record cut off by the episode's end is dropped
        buf += chunk
        at = 0
        while len(buf) - at >= HEADER.size:
            kind, n = HEADER.unpack_from(buf, at)
            if len(buf) - at - HEADER.size < n:
                break
            yield kind, bytes(buf[at + HEADER.size:at + HEADER.size + n])
            at += HEADER.size + n
        del buf[:at]


def main(argv: list[str] | None = None) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    # a loop at real-time priority may have started us (a ROS 2 node's threads inherit it): the
    # writer is not part of the loop and must never take a core from it
    with contextlib.suppress(OSError, AttributeError):
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    ap = argparse.ArgumentParser(prog="python -m pegtube.logs.writer")
    ap.add_argument("path", help="the MCAP file ('': none, the live view only)")
    ap.add_argument("--peg-radius-mm", type=float, required=True)
    ap.add_argument("--base-frame", default="base_link")
    ap.add_argument("--tool-frame", default="tcp")
    ap.add_argument("--view-port", type=int)
    a = ap.parse_args(argv)
    try:
        out = _Out(a.path, a.view_port)
    except Exception as exc:
        what = f"the live view on 127.0.0.1:{a.view_port}" if a.view_port is not None else a.path
        print(f"error: cannot open {what}: {exc}", flush=True)
        return 2
    print("ready", flush=True)
    tr = Translator(out, a.peg_radius_mm, a.base_frame, a.tool_frame)
    handlers = {CYCLE: (CYCLE_RECORD, tr.cycle), POSE: (POSE_RECORD, tr.pose_only),
                PROFILE: (PROFILE_RECORD, tr.profile)}
    try:
        for kind, payload in records(sys.stdin.fileno()):
            if kind == NOTE:
                tr.note(payload)
            else:
                rec, fn = handlers[kind]
                fn(rec.unpack(payload))
    finally:
        out.finish()
    print(f"{sum(out.count.values())} messages on {len(out.count)} channels", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
