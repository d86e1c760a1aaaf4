"""Episode logs: MCAP with ROS 2 types, read back by software pegtube did not write (rosbags).

Per-cycle channels hold one message per traced cycle, equal to the episode result's trace; the
frames chain; the types are the standard ROS 2 ones; an episode killed mid-rotation (SIGTERM or
an exception) leaves a readable log up to its end; a stalled writer never stalls the loop.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
rosbags = pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from cli import pegtube_cli  # noqa: E402
from pegtube.control.robot import ToolPose  # noqa: E402
from pegtube.demo import PAPER_OFFSET_MM, PAPER_PEG, PAPER_TILT_DEG, PAPER_TUBE  # noqa: E402
from pegtube.errors import PegtubeError  # noqa: E402
from pegtube.logs import EpisodeLog  # noqa: E402
from pegtube.logs.ros_types import DEFINITIONS  # noqa: E402

PER_CYCLE = ("/pegtube/tcp_pose", "/pegtube/target_pose", "/pegtube/wrench", "/pegtube/wrench/compensated",
             "/pegtube/wrench/compensated_raw", "/pegtube/wrench/tool", "/tf", "/pegtube/sim/true_force")
ROOT = Path(__file__).resolve().parent.parent


def read(path: Path) -> tuple[dict[str, list], dict[str, str]]:
    """topic -> [(stamp s, message)], topic -> type, with rosbags."""
    msgs: dict[str, list] = defaultdict(list)
    with AnyReader([path]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, t_ns, raw in r.messages():
            msgs[conn.topic].append((t_ns * 1e-9, r.deserialize(raw, conn.msgtype)))
    return msgs, types


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    pytest.importorskip("mujoco")
    from pegtube.sim.episode import run_episode

    path = tmp_path_factory.mktemp("log") / "episode.mcap"
    with EpisodeLog(path, PAPER_PEG.radius_mm) as log:
        res = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=3,
                          recorder=log)
    assert res.success
    return res, *read(path), path


def logged_path(logged):
    return logged[3]


def test_every_cycle_is_logged_with_the_trace_values_and_standard_types(logged):
    res, msgs, types, _ = logged
    tr = res.trace
    n = len(tr["time_s"])
    for topic in PER_CYCLE:
        assert len(msgs[topic]) == n, topic
    assert types["/pegtube/tcp_pose"] == "geometry_msgs/msg/PoseStamped"
    assert types["/pegtube/wrench/compensated"] == "geometry_msgs/msg/WrenchStamped"
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert types["/pegtube/events"] == "std_msgs/msg/String"
    stamps = np.array([t for t, _ in msgs["/pegtube/tcp_pose"]])
    np.testing.assert_allclose(stamps, tr["time_s"], atol=1e-9)  # the robot's clock
    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                    for _, m in msgs["/pegtube/tcp_pose"]]) * 1000.0
    np.testing.assert_allclose(pos, np.column_stack([tr["x_mm"], tr["y_mm"], tr["z_mm"]]), atol=1e-9)
    # the orientation, decoded by scipy: the peg axis leans by the tilt toward the azimuth
    q = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w]
                  for _, m in msgs["/pegtube/tcp_pose"]])
    axis = Rotation.from_quat(q).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.degrees(np.arccos(np.clip(axis[:, 2], -1, 1))), tr["tilt_deg"], atol=1e-6)
    leaning = np.asarray(tr["tilt_deg"]) > 1.0
    az = np.degrees(np.arctan2(axis[:, 1], axis[:, 0]))
    d = (az - np.asarray(tr["azimuth_deg"]) + 180.0) % 360.0 - 180.0
    assert leaning.sum() > 100 and np.max(np.abs(d[leaning])) < 1e-6
    fz = [m.wrench.force.z for _, m in msgs["/pegtube/wrench/compensated"]]
    np.testing.assert_allclose(fz, tr["fz_filtered_n"], atol=1e-12)
    fz_raw = [m.wrench.force.z for _, m in msgs["/pegtube/wrench/compensated_raw"]]
    np.testing.assert_allclose(fz_raw, tr["fz_raw_n"], atol=1e-12)
    # the wrench in the tool frame is the compensated one turned by the measured orientation
    base = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                     for _, m in msgs["/pegtube/wrench/compensated"]])
    tool = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                     for _, m in msgs["/pegtube/wrench/tool"]])
    np.testing.assert_allclose(Rotation.from_quat(q).apply(tool), base, atol=1e-9)
    assert {m.header.frame_id for _, m in msgs["/pegtube/wrench/tool"]} == {"tcp"}
    true = [m.data for _, m in msgs["/pegtube/sim/true_force"]]
    assert 0.5 * res.extra["peak_true_force_n"] < max(true) <= res.extra["peak_true_force_n"] + 1e-9


def test_logging_changes_nothing_in_the_episode(logged):
    """The same episode without a log: the same result, field for field, trace included (the
    loop's timing on this PC's clock and the physics' wall time aside)."""
    from pegtube.sim.episode import run_episode

    res = logged[0]
    plain = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=3)
    a, b = res.to_dict(), plain.to_dict()
    for d in (a, b):
        d.pop("loop")
        d["extra"].pop("physics_wall_s")
    assert a == b


def test_the_frames_chain_base_tool_rim_and_the_rim_is_the_lowest_point(logged):
    res, msgs, _, _ = logged
    k = len(msgs["/tf"]) // 2  # a cycle in the rotation or after
    for _, m in msgs["/tf"][:: max(1, len(msgs["/tf"]) // 50)]:
        frames = {(t.header.frame_id, t.child_frame_id): t.transform for t in m.transforms}
        assert set(frames) == {("base_link", "tcp"), ("tcp", "peg_rim"), ("base_link", "tcp_target")}
    rotating = [i for i, ph in enumerate(res.trace["phase"]) if res.trace["tilt_deg"][i] > 5.0]
    k = rotating[len(rotating) // 2]
    m = msgs["/tf"][k][1]
    tf = {t.child_frame_id: t.transform for t in m.transforms}

    def vec(v):
        return np.array([v.x, v.y, v.z])

    R = Rotation.from_quat([tf["tcp"].rotation.x, tf["tcp"].rotation.y, tf["tcp"].rotation.z,
                            tf["tcp"].rotation.w])
    rim = vec(tf["tcp"].translation) + R.apply(vec(tf["peg_rim"].translation))
    # brute force: the rim circle in the base frame, its lowest point
    phi = np.radians(np.arange(0.0, 360.0, 0.01))
    circle = vec(tf["tcp"].translation) + R.apply(
        np.column_stack([np.cos(phi), np.sin(phi), 0 * phi]) * PAPER_PEG.radius_mm / 1000.0)
    assert np.linalg.norm(rim - circle[np.argmin(circle[:, 2])]) < 1e-6


def test_profile_estimate_phases_and_outcome_are_logged(logged):
    res, msgs, _, _ = logged
    depth = [m.point.z * 1000.0 for _, m in msgs["/pegtube/profile"]]
    np.testing.assert_allclose(depth, res.profile["depth_mm"], atol=1e-9)
    turn = [math.degrees(m.point.x) for _, m in msgs["/pegtube/profile"]]
    np.testing.assert_allclose(turn, res.profile["alpha_deg"], atol=1e-9)
    # the azimuth alone, sample for sample (the profile plot's x on a topic of its own)
    assert [t for t, _ in msgs["/pegtube/profile/azimuth"]] == [t for t, _ in msgs["/pegtube/profile"]]
    np.testing.assert_allclose([math.degrees(m.data) for _, m in msgs["/pegtube/profile/azimuth"]],
                               res.profile["alpha_deg"], atol=1e-9)
    est = json.loads(msgs["/pegtube/estimate"][-1][1].data)
    (_, hole), = msgs["/pegtube/estimate/hole"][-1:]
    assert hole.header.frame_id == "base_link"  # a pose there, which 3-D panels draw
    np.testing.assert_allclose([hole.pose.position.x * 1e3, hole.pose.position.y * 1e3],
                               est["hole_xy_mm"], atol=1e-9)
    assert est["hole_direction_deg"] == pytest.approx(res.estimate["hole_direction_deg"], abs=1e-12)
    phases = [json.loads(m.data)["phase"] for _, m in msgs["/pegtube/phase"]]
    assert phases == [p.name for p in res.phases]
    notes = [json.loads(m.data) for _, m in msgs["/pegtube/episode"]]
    assert [n["event"] for n in notes] == ["start", "end", "truth"]
    end = notes[1]
    assert end["event"] == "end" and end["success"] is True and end["outcome"] == res.outcome
    events = [json.loads(m.data)["text"] for _, m in msgs["/pegtube/events"]]
    assert [line.split("] ", 1)[1][11:] for line in res.log] == events
    assert not msgs["/pegtube/safety"]


def test_the_definitions_are_the_ros2_ones():
    """Against the ROS 2 wheels' .msg files where installed, and rosbags' Kilted type store."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    share = Path(sys.prefix) / "share"
    compared = 0
    for name, text in DEFINITIONS.items():
        fields = [line.split()[:2] for line in text.splitlines()]
        theirs = ts.fielddefs[name][1]
        assert [f[1] for f in fields] == [f[0] for f in theirs], name
        pkg, _, typ = name.split("/")
        msg = share / pkg / "msg" / f"{typ}.msg"
        if msg.exists():
            lines = [line.split("#")[0].strip() for line in msg.read_text().splitlines()]
            lines = [" ".join(line.split()) for line in lines if line]
            assert lines == [" ".join(line.split()) for line in text.splitlines()], name
            compared += 1
    if share.joinpath("geometry_msgs").exists():  # the full set-up has the ROS 2 wheels
        assert compared >= 10


KILLED = """
import os, signal, sys
from pegtube.errors import PegtubeError  # noqa: E402
from pegtube.demo import PAPER_OFFSET_MM, PAPER_PEG, PAPER_TILT_DEG, PAPER_TUBE
from pegtube.logs import EpisodeLog
from pegtube.sim.episode import run_episode

class Killing(EpisodeLog):
    n = 0
    def profile(self, t_s, azimuth_deg, depth_mm):
        super().profile(t_s, azimuth_deg, depth_mm)
        self.n += 1
        if self.n == 120:
            print("killing", flush=True)
            os.kill(os.getpid(), signal.SIGTERM)

log = Killing(sys.argv[1], PAPER_PEG.radius_mm)
print("writer", log._proc.pid, flush=True)
run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=1, recorder=log)
print("not killed")
"""


def _wait_for_exit(pid: int, timeout_s: float = 30.0) -> None:
    """Until process ``pid`` has ended (the writer finished the file)."""
    import time

    t_end = time.monotonic() + timeout_s
    while Path(f"/proc/{pid}").exists():
        assert time.monotonic() < t_end, f"the log writer {pid} did not end within {timeout_s} s"
        time.sleep(0.05)


def test_an_episode_killed_mid_rotation_leaves_a_readable_log(tmp_path):
    pytest.importorskip("mujoco")
    path = tmp_path / "killed.mcap"
    p = subprocess.run([sys.executable, "-c", KILLED, str(path)], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "MUJOCO_GL": "egl"})
    assert p.returncode == -signal.SIGTERM, p.stderr
    assert "killing" in p.stdout and "not killed" not in p.stdout
    _wait_for_exit(int(p.stdout.split("writer ")[1].split()[0]))
    msgs, _ = read(path)
    assert len(msgs["/pegtube/profile"]) == 120  # every sample up to the kill
    assert json.loads(msgs["/pegtube/phase"][-1][1].data)["phase"] == "rotate"
    assert len(msgs["/pegtube/tcp_pose"]) == len(msgs["/pegtube/wrench"]) > 120


def test_an_exception_mid_rotation_leaves_a_readable_log(tmp_path):
    pytest.importorskip("mujoco")
    from pegtube.sim.episode import run_episode

    class Interrupting(EpisodeLog):
        n = 0

        def profile(self, t_s, azimuth_deg, depth_mm):
            super().profile(t_s, azimuth_deg, depth_mm)
            self.n += 1
            if self.n == 60:
                raise KeyboardInterrupt  # what Ctrl-C raises in the loop

    path = tmp_path / "interrupted.mcap"
    with pytest.raises(KeyboardInterrupt), Interrupting(path, PAPER_PEG.radius_mm) as log:
        run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=1, recorder=log)
    msgs, _ = read(path)
    assert len(msgs["/pegtube/profile"]) == 60


def test_a_stalled_writer_never_stalls_the_loop_records_are_dropped_and_counted(tmp_path):
    """Against a robot on its own clock (lossless=False) a stopped writer costs records, not time."""
    path = tmp_path / "stalled.mcap"
    log = EpisodeLog(path, 5.0, lossless=False)
    os.kill(log._proc.pid, signal.SIGSTOP)
    p = ToolPose(1.0, 2.0, 3.0, 7.5, 45.0)
    w = np.arange(6.0)
    n = 20000  # about 5 MB of records: more than the pipe holds

    def loop():
        for k in range(n):
            log.cycle(k * 0.004, p, p, w, w, w, "rotate")

    try:
        th = threading.Thread(target=loop, daemon=True)
        th.start()
        th.join(60.0)
        assert not th.is_alive(), "the loop waited on the stopped writer"
    finally:
        os.kill(log._proc.pid, signal.SIGCONT)
    assert 0 < log.dropped < n
    assert "records dropped" in log.close()
    msgs, _ = read(path)
    assert len(msgs["/pegtube/tcp_pose"]) == n - log.dropped
    stamps = [t for t, _ in msgs["/pegtube/tcp_pose"]]
    assert stamps == sorted(stamps)  # whole records, in order
    assert json.loads(msgs["/pegtube/log"][0][1].data)["dropped_records"] == log.dropped


def test_cli_logs_and_bad_log_paths_are_one_line_errors(tmp_path):
    pytest.importorskip("mujoco")
    parts = ["--peg-radius", "9.42", "--inner-radius", "9.7", "--outer-radius", "12.7", "--tilt", "7.5",
             "--offset", "2", "1"]
    bad_paths = ((tmp_path / "x.txt", "ending in .mcap"), (tmp_path / "no" / "x.mcap", "does not exist"))
    for bad, needle in bad_paths:
        p = pegtube_cli("simulate", *parts, "--log", str(bad))
        assert p.returncode == 2 and needle in p.stderr and "Traceback" not in p.stderr
    out = tmp_path / "sim.mcap"
    p = pegtube_cli("simulate", *parts, "--log", str(out), "--json")
    assert p.returncode == 0, p.stderr
    assert f"written {out}" in p.stderr
    msgs, _ = read(out)
    assert len(msgs["/pegtube/tcp_pose"]) > 500


def test_a_campaign_logs_the_trials_asked_for_and_replay_logs_the_same_episode(tmp_path):
    pytest.importorskip("mujoco")
    out, logs = tmp_path / "c.csv", tmp_path / "logs"

    cli = pegtube_cli  # in this process; the campaign without Dask (--workers 0)
    p = cli("campaign", "--out", str(out), "--trials", "1", "--strategies", "force", "--offset-frac", "0.5",
            "--workers", "0", "--no-progress", "--log-dir", str(logs), "--log-trials", "all")
    assert p.returncode == 0, p.stderr
    assert "1 trials logged" in p.stdout and "(1 replayed the same as their rows)" in p.stdout
    p = cli("replay", str(out), "--trial", "0", "--strategy", "force", "--log", str(tmp_path / "r.mcap"))
    assert p.returncode == 0, p.stderr
    a, _ = read(logs / "force_none_0.mcap")
    b, _ = read(tmp_path / "r.mcap")
    assert len(a["/pegtube/tcp_pose"]) > 100
    assert [(t, m.pose.position.z) for t, m in a["/pegtube/tcp_pose"]] == \
        [(t, m.pose.position.z) for t, m in b["/pegtube/tcp_pose"]]


def test_report_draws_an_episode_from_its_log_as_from_the_result(logged, tmp_path):
    from pegtube.logs.read import read_episode

    res = logged[0]
    back, peg, tube, tilt = read_episode(logged_path(logged))
    assert (peg, tube, tilt) == (PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG)
    for k in ("time_s", "x_mm", "y_mm", "z_mm", "fz_raw_n", "fz_filtered_n", "phase"):
        np.testing.assert_allclose(back.trace[k], res.trace[k], atol=1e-9, err_msg=k)
    np.testing.assert_allclose(back.trace["tilt_deg"], res.trace["tilt_deg"], atol=1e-6)
    np.testing.assert_allclose(back.profile["depth_mm"], res.profile["depth_mm"], atol=1e-9)
    assert [(p.name, p.start_s) for p in back.phases] == [(p.name, p.start_s) for p in res.phases]
    assert (back.success, back.outcome, back.true_offset_mm) == (True, res.outcome, res.true_offset_mm)
    assert back.robot_time_s == pytest.approx(res.robot_time_s, abs=1e-9)
    import matplotlib.image

    from pegtube.report.episode import plot_episode

    plot_episode(res, PAPER_PEG, PAPER_TUBE, PAPER_TILT_DEG, str(tmp_path / "direct.png"))
    res.save(tmp_path / "episode.json")
    for source in (logged_path(logged), tmp_path / "episode.json"):  # the log, and the saved result
        png = tmp_path / f"from_{source.suffix[1:]}.png"
        p = pegtube_cli("report", str(source), "--plot", str(png))
        assert p.returncode == 0, p.stderr
        assert "inserted after" in p.stdout
        # the same figure, pixel for pixel, as the one drawn from the episode itself
        np.testing.assert_array_equal(matplotlib.image.imread(png),
                                      matplotlib.image.imread(tmp_path / "direct.png"))
    p = pegtube_cli("report", str(logged_path(logged)))
    assert p.returncode == 2 and "give --plot" in p.stderr


def test_the_live_view_serves_the_channels_on_loopback_in_foxglove_protocol():
    """A Foxglove WebSocket client (``websockets``) subscribes and decodes a pose pegtube sent."""
    pytest.importorskip("foxglove")
    ws = pytest.importorskip("websockets.sync.client")
    import socket
    import struct

    from rosbags.typesys import Stores, get_typestore

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = EpisodeLog(None, 5.0, view_port=port)
    try:
        # listening on loopback only: /proc/net/tcp's local address of the port is 127.0.0.1
        listening = [line.split() for line in Path("/proc/net/tcp").read_text().splitlines()[1:]]
        mine = [f[1] for f in listening if f[3] == "0A" and int(f[1].split(":")[1], 16) == port]
        assert mine == [f"0100007F:{port:04X}"], mine
        v6 = [line.split() for line in Path("/proc/net/tcp6").read_text().splitlines()[1:]]
        assert not [f for f in v6 if int(f[1].split(":")[1], 16) == port]  # nor on IPv6
        with ws.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10,
                        close_timeout=2) as c:
            channels = {}
            while "/pegtube/tcp_pose" not in channels:
                msg = json.loads(c.recv(timeout=10))
                if msg["op"] == "advertise":
                    channels.update({ch["topic"]: ch for ch in msg["channels"]})
            ch = channels["/pegtube/tcp_pose"]
            assert ch["encoding"] == "cdr" and ch["schemaName"] == "geometry_msgs/msg/PoseStamped"
            c.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": ch["id"]}]}))
            p = ToolPose(12.5, -3.0, 40.0, 7.5, 30.0)
            for k in range(200):  # until the subscription is in place
                log.cycle(k * 0.01, p, p, np.zeros(6), np.zeros(6), np.zeros(6), "rotate")
                try:
                    data = c.recv(timeout=0.05)
                except TimeoutError:
                    continue
                if isinstance(data, bytes):
                    break
            assert isinstance(data, bytes) and data[0] == 1  # a message data frame
            sub, _ = struct.unpack_from("<IQ", data, 1)
            assert sub == 7
            ts = get_typestore(Stores.ROS2_KILTED)
            pose = ts.deserialize_cdr(data[13:], "geometry_msgs/msg/PoseStamped")
            assert (pose.pose.position.x, pose.pose.position.z) == pytest.approx((0.0125, 0.040))
            assert pose.header.frame_id == "base_link"
    finally:
        log.close()


def test_a_taken_view_port_is_a_one_line_error_before_anything_moves():
    pytest.importorskip("foxglove")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(PegtubeError, match=f"127.0.0.1:{port}"):
            EpisodeLog(None, 5.0, view_port=port)


def test_the_foxglove_layout_names_only_channels_and_fields_the_log_has(logged):
    """docs/foxglove-layout.json's message paths exist in a logged episode (topic, then fields)."""
    _, msgs, _, _ = logged
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    paths = []
    for panel in layout["configById"].values():
        paths += [p["value"] for p in panel.get("paths", [])]
        paths += [panel[k]["value"] for k in ("xAxisPath",) if k in panel]
        paths += [panel["topicPath"]] if "topicPath" in panel else []
        paths += [f"{t}." for t in panel.get("topics", {})]
    assert len(paths) >= 8
    for path in paths:
        topic, _, fields = path.partition(".")
        assert msgs.get(topic), f"{path}: no messages on {topic}"
        value = msgs[topic][0][1]
        for f in filter(None, fields.split(".")):
            value = getattr(value, f)
        assert fields == "" or fields.endswith(".") or isinstance(value, float), path


def test_an_abort_logs_the_check_that_fired_and_the_retract(tmp_path):
    """A NaN reading (at 4 s): /pegtube/safety names the fault; the retract's cycles have a
    pose and a set-point (they read no wrench) and follow the last traced cycle."""
    pytest.importorskip("mujoco")
    from pegtube.sim import CellConfig, fault_class
    from pegtube.sim.episode import run_episode

    path = tmp_path / "fault.mcap"
    with EpisodeLog(path, PAPER_PEG.radius_mm) as log:
        res = run_episode(PAPER_PEG, PAPER_TUBE, PAPER_OFFSET_MM, tilt_deg=PAPER_TILT_DEG, seed=2,
                          cell=CellConfig(faults=fault_class("ft-nan-mid-rotation")), recorder=log)
    assert not res.success and res.fault == "sensor-fault"
    msgs, _ = read(path)
    (_, fired), = msgs["/pegtube/safety"]
    note = json.loads(fired.data)
    assert note["fault"] == "sensor-fault" and note["message"] == res.outcome
    assert note["phase"] == [p.name for p in res.phases if p.name != "retract"][-1]
    n = len(res.trace["time_s"])
    assert len(msgs["/pegtube/wrench"]) == n
    retract = msgs["/pegtube/tcp_pose"][n:]
    assert len(retract) > 10  # backed away, cycle by cycle
    assert min(t for t, _ in retract) > res.trace["time_s"][-1]
    z = [m.pose.position.z for _, m in retract]
    assert z[-1] > z[0] + 1e-3  # up, away from the part
