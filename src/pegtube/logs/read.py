"""An episode back from its MCAP log: the result (trace, profile, phases, outcome) and the parts.

Read with the MCAP libraries' own ROS 2 decoder; what :func:`pegtube.report.episode.plot_episode`
draws. Units back in the controller's (mm, deg).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pegtube.control.outcome import EpisodeResult, PhaseRecord
from pegtube.control.phase import PHASE_IDS
from pegtube.errors import PegtubeError
from pegtube.geometry import Peg, Tube


def _tilt_azimuth(q: Any) -> tuple[float, float]:
    """(tilt, azimuth) [deg] of the peg axis of an orientation quaternion."""
    from scipy.spatial.transform import Rotation

    ax = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([0.0, 0.0, 1.0])
    return math.degrees(math.acos(max(-1.0, min(1.0, ax[2])))), math.degrees(math.atan2(ax[1], ax[0])) % 360.0


def read_episode(path: str | Path) -> tuple[EpisodeResult, Peg, Tube, float]:
    """The last episode of a log: its result, the peg, the tube and the search tilt [deg].

    Raises:
        PegtubeError: if the file is not an episode log pegtube wrote.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    res = EpisodeResult()
    tr: dict[str, list[float]] = {k: [] for k in ("time_s", "x_mm", "y_mm", "z_mm", "tilt_deg",
                                                 "azimuth_deg", "fz_raw_n", "fz_filtered_n", "phase")}
    prof: dict[str, list[float]] = {"alpha_deg": [], "depth_mm": [], "time_s": []}
    start: dict[str, Any] | None = None
    phase = math.nan
    try:
        with open(path, "rb") as f:
            messages = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
        for _, channel, _, msg in messages:
            topic = channel.topic
            if topic == "/pegtube/episode":
                note = json.loads(msg.data)
                if note["event"] == "start":  # a new episode: the last one is the one shown
                    res, start = EpisodeResult(), note
                    tr = {k: [] for k in tr}
                    prof = {k: [] for k in prof}
                elif note["event"] == "end":
                    res.success, res.outcome, res.fault = note["success"], note["outcome"], note["fault"]
                    res.robot_time_s = note["t_s"] - start["t_s"] if start else 0.0
                elif note["event"] == "truth":
                    res.true_offset_mm = note["true_offset_mm"]
                    res.true_hole_direction_deg = note["true_hole_direction_deg"]
            elif topic == "/pegtube/phase":
                note = json.loads(msg.data)
                if res.phases:
                    res.phases[-1].end_s = note["t_s"]
                res.phases.append(PhaseRecord(note["phase"], note["t_s"]))
                phase = float(PHASE_IDS[note["phase"]])
            elif topic == "/pegtube/tcp_pose":
                tr["time_s"].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                p = msg.pose.position
                tr["x_mm"].append(p.x * 1000.0)
                tr["y_mm"].append(p.y * 1000.0)
                tr["z_mm"].append(p.z * 1000.0)
                tilt, az = _tilt_azimuth(msg.pose.orientation)
                tr["tilt_deg"].append(tilt)
                tr["azimuth_deg"].append(az)
                tr["phase"].append(phase)
            elif topic == "/pegtube/wrench/compensated":
                tr["fz_filtered_n"].append(msg.wrench.force.z)
            elif topic == "/pegtube/wrench/compensated_raw":
                tr["fz_raw_n"].append(msg.wrench.force.z)
            elif topic == "/pegtube/profile":
                prof["alpha_deg"].append(math.degrees(msg.point.x))
                prof["depth_mm"].append(msg.point.z * 1000.0)
                prof["time_s"].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            elif topic == "/pegtube/estimate":
                res.estimate = json.loads(msg.data)
                res.hole_direction_deg = res.estimate.get("hole_direction_deg")
    except (McapError, OSError, ValueError, KeyError) as exc:
        raise PegtubeError(f"{path}: not a readable pegtube episode log ({type(exc).__name__}: "
                           f"{exc})") from None
    if start is None:
        raise PegtubeError(f"{path}: no episode in this log (no start on /pegtube/episode)")
    if res.phases and math.isnan(res.phases[-1].end_s) and tr["time_s"]:
        res.phases[-1].end_s = tr["time_s"][-1]
    if res.outcome == "not run":
        res.outcome = "the log ends before the episode did (interrupted)"
        res.robot_time_s = tr["time_s"][-1] - start["t_s"] if tr["time_s"] else 0.0
    n = min(len(v) for v in tr.values())  # a log cut mid-cycle: whole cycles only
    res.trace = {k: v[:n] for k, v in tr.items()}
    res.profile = prof
    return res, Peg(**start["peg"]), Tube(**start["tube"]), float(start["tilt_deg"])
