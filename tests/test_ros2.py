"""ROS 2: the topics adapter against a node that plays the robot, and the action node with a client.

Every process here runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (checked), its own
``ROS_DOMAIN_ID`` and ``ROS_LOG_DIR``; every process has a deadline and is killed after it.
"""

import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ros2 extra is part of make test's environment")

import pegtube as pt
from cli import pegtube_cli
from pegtube.control import InsertionConfig, InsertionController, ToolPose
from pegtube.robots import GuardLimits
from pegtube.robots.ros2 import Ros2Config, Ros2Robot, fill_pose_msg, tool_pose_from_msg

# one worker runs every test that keeps a wall clock, one after another (make test: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("realtime")

PEG, TUBE = pt.Peg(9.42), pt.Tube(9.70, 12.65)
FIG5 = (-7.53, -7.2)
CFG = Ros2Config(timeout_s=3.0)  # a loaded 2-core CI host: generous deadlines, same logic
GOAL_TOML = """
[parts]
peg_radius_mm = 9.42
inner_radius_mm = 9.70
outer_radius_mm = 12.65
[search]
tilt_deg = 7.5
surface_z_mm = 0.0
"""


@pytest.fixture(autouse=True)
def localhost_dds(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(60 + os.getpid() % 40))
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "roslog"))
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    yield
    leftover = [p for p in Proc.started if p.p.poll() is None]
    for p in Proc.started:  # a test that failed before its own close must not leave a driver
        p.close()           # publishing into the next test's domain
    Proc.started.clear()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert not leftover, f"{len(leftover)} child process(es) left running by the test"


class Proc:
    """A child process with a deadline; killed (not only terminated: rclpy catches SIGTERM)."""

    started: ClassVar[list] = []  # by the running test (closed at its teardown)

    def __init__(self, *args, ready="ready"):
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # DDS stays on this machine
        Proc.started.append(self)
        self.p = subprocess.Popen(
            [sys.executable, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=dict(os.environ),
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = self.p.stdout.readline()
            if ready in line:
                return
            if self.p.poll() is not None:
                raise AssertionError(f"{args} exited: {self.p.stderr.read()}")
        raise AssertionError(f"{args} not ready within 60 s")

    def close(self):
        if self.p.stdout is not None and self.p.stdout.closed:
            return ""  # closed already
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=5)
        err = self.p.stderr.read() if self.p.stderr else ""
        for stream in (self.p.stdout, self.p.stderr):
            if stream:
                stream.close()
        return err


def cell_node(*extra):
    return Proc("-m", "pegtube.sim.peers.ros2", "--offset", *map(str, FIG5), "--max-seconds", "240", *extra)


def episode_through_ros2(*node_args):
    """A Fig. 5 episode through the ROS 2 link against a cell node started with ``node_args``."""
    node = cell_node(*node_args)
    try:
        # a lock-step peer: it waits for the targets
        with Ros2Robot(CFG, simulated_time=True).connect() as robot:
            return InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
    finally:
        node.close()


def test_pose_conversion_is_exact_and_rep103():
    from geometry_msgs.msg import Pose
    from scipy.spatial.transform import Rotation

    R_vert = Rotation.from_quat([1.0, 0.0, 0.0, 0.0]).as_matrix()  # tool pointing down
    for tp in (ToolPose(12.5, -3.25, 401.0, 0.0, 0.0), ToolPose(-7.53, -7.2, 1.2, 7.5, 223.0)):
        msg = Pose()
        fill_pose_msg(msg, tp, R_vert)
        assert msg.position.z == pytest.approx(tp.z_mm / 1000.0)  # metres on the wire
        back = tool_pose_from_msg(msg, R_vert)
        assert (back.x_mm, back.y_mm, back.z_mm) == pytest.approx((tp.x_mm, tp.y_mm, tp.z_mm), abs=1e-9)
        assert back.tilt_deg == pytest.approx(tp.tilt_deg, abs=1e-9)
        if tp.tilt_deg:
            assert back.azimuth_deg == pytest.approx(tp.azimuth_deg, abs=1e-9)
        # the tool's z axis (REP 103 quaternion x y z w) points down, leaning toward the azimuth
        q = msg.orientation
        axis = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()[:, 2]
        t, a = math.radians(tp.tilt_deg), math.radians(tp.azimuth_deg)
        np.testing.assert_allclose(
            -axis, [math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)], atol=1e-9
        )


def test_fig5_episode_through_ros2_is_the_simulated_one():
    from pegtube.sim import run_episode

    res = episode_through_ros2()
    direct = run_episode(PEG, TUBE, FIG5, seed=0)
    assert res.success and res.evidence.proven, res.outcome
    assert direct.success
    assert abs(res.hole_direction_deg - direct.hole_direction_deg) < 0.05
    assert res.robot_time_s == pytest.approx(direct.robot_time_s, abs=0.013)


def test_a_wrench_in_the_tool_frame_is_turned_to_the_base():
    res = episode_through_ros2("--wrench-frame", "tool")
    assert res.success, res.outcome


def test_a_stale_wrench_stamp_is_a_sensor_fault():
    res = episode_through_ros2("--freeze-wrench-after", "3.0")
    assert not res.success and res.fault == "sensor-fault", res.outcome
    assert "old" in res.outcome and res.robot_time_s < 4.0
    assert res.phases[-1].name == "retract"


def test_a_nan_wrench_stops_within_a_cycle():
    res = episode_through_ros2("--nan-wrench-after", "3.0")
    assert not res.success and res.fault == "robot-error", res.outcome
    assert "non-finite wrench" in res.outcome
    trace_t = np.asarray(res.trace["time_s"])
    assert trace_t.max() < 3.0 + 0.012 + 1e-6  # not one control cycle on a NaN


class Impostor:
    """Another node publishing a pose on the driver's topic (a bag, a second driver, a test rig)."""

    def __init__(self, topic="/pegtube/tcp_pose"):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("impostor", context=self.ctx)
        pub = self.node.create_publisher(PoseStamped, topic, 10)

        def tick():
            msg = PoseStamped()
            msg.header.frame_id = "base_link"
            msg.header.stamp.sec = 10**6  # "newer" than anything the driver stamps
            msg.pose.position.z = 0.5
            msg.pose.orientation.x = 1.0
            pub.publish(msg)

        self.node.create_timer(0.01, tick)
        self.exec = SingleThreadedExecutor(context=self.ctx)
        self.exec.add_node(self.node)
        self.stop = False

        def spin():
            while not self.stop and self.ctx.ok():
                self.exec.spin_once(timeout_sec=0.05)

        self.thread = threading.Thread(target=spin, daemon=True)
        self.thread.start()

    def close(self):
        self.stop = True
        self.thread.join(timeout=5)
        self.exec.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.ctx.shutdown()


def test_a_second_pose_publisher_arriving_mid_episode_is_refused():
    """(One present before connect: the next test, 12 times.)"""
    node = cell_node()
    try:
        with Ros2Robot(CFG).connect() as robot:
            ctl = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0))
            state = {"n": 0, "imp": None}

            def arrive():  # the impostor starts publishing mid-episode
                state["n"] += 1
                if state["n"] == 150:
                    state["imp"] = Impostor()

            robot.on_cycle = arrive
            try:
                res = ctl.run()
            finally:
                if state["imp"] is not None:
                    state["imp"].close()
    finally:
        node.close()
    assert not res.success and res.fault == "robot-error", res.outcome
    # named as a second publisher once DDS has discovered it; its first message can come before
    # that, and then the link's guard stops on the runaway (under load in CI: once)
    causes = ("publishers on /pegtube/tcp_pose", "stamp jumped", "runaway")
    assert any(why in res.outcome for why in causes), res.outcome
    z = np.asarray(res.trace["z_mm"])
    assert np.all(np.isfinite(z)) and z.max() < 20.0  # the impostor's z = 500 mm was never used


def test_a_driver_that_stops_is_a_link_error_that_names_the_domain():
    """A driver that dies (or a DDS domain that no longer reaches it) is a one-line link error
    naming what to check: the domain and the discovery range (a ROS 2 dry run with another
    ROS_DOMAIN_ID said only 'no new pose within 0.5 s')."""
    node = cell_node()
    try:
        with Ros2Robot(CFG, simulated_time=True).connect() as robot:
            ctl = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0))
            count = {"n": 0}

            def die():
                count["n"] += 1
                if count["n"] == 100:
                    node.p.kill()
                    node.p.wait(timeout=5)

            robot.on_cycle = die
            res = ctl.run()
    finally:
        node.close()
    assert not res.success and res.fault == "robot-error", res.outcome
    assert "no new pose on /pegtube/tcp_pose" in res.outcome, res.outcome
    assert f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" in res.outcome
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in res.outcome


class Client:
    """An action client in its own context (the test is the user's program)."""

    def __init__(self):
        import rclpy
        from pegtube_interfaces.action import Insert
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor

        self.Insert = Insert
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("pegtube_test_client", context=self.ctx)
        self.exec = SingleThreadedExecutor(context=self.ctx)
        self.exec.add_node(self.node)
        self.client = ActionClient(self.node, Insert, "insert")
        assert self.client.wait_for_server(timeout_sec=30.0)
        self.feedback = []

    def spin_until(self, future, seconds):
        deadline = time.monotonic() + seconds
        while not future.done() and time.monotonic() < deadline:
            self.exec.spin_once(timeout_sec=0.05)
        assert future.done(), "no answer in time"
        return future.result()

    def send(self, toml):
        goal = self.Insert.Goal()
        goal.cell_toml = toml
        fut = self.client.send_goal_async(goal, feedback_callback=lambda m: self.feedback.append(m.feedback))
        handle = self.spin_until(fut, 30)
        assert handle.accepted
        return handle

    def close(self):
        self.client.destroy()
        self.exec.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.ctx.shutdown()


def serve(*params):
    return Proc(
        "-m",
        "pegtube.cli",
        "ros2-serve",
        "--max-seconds",
        "240",
        "-p",
        "timeout_s:=3.0",
        *(x for p in params for x in ("-p", p)),
        ready="offers insert",
    )


def test_the_action_inserts_with_feedback_and_says_why_a_goal_is_bad(tmp_path):
    """... and logs the episode in MCAP where its node's ``log_dir`` parameter says."""
    from action_msgs.msg import GoalStatus

    node, server = cell_node(), serve(f"log_dir:={tmp_path}")
    client = Client()
    try:
        bad = client.send(GOAL_TOML.replace("tilt_deg = 7.5", "tilt_deg = '7.5'"))
        res = client.spin_until(bad.get_result_async(), 60)
        assert res.status == GoalStatus.STATUS_ABORTED and not res.result.success
        assert "goal: [search]" in res.result.outcome
        assert "tilt_deg='7.5' is not a number" in res.result.outcome
        loose = client.send(GOAL_TOML + "[search.safety]\nforce_limit_n = 80\n")  # the node's is 40
        res = client.spin_until(loose.get_result_async(), 60)
        assert res.status == GoalStatus.STATUS_ABORTED and not res.result.success
        assert "loosens the cell's limits: force_limit_n = 80" in res.result.outcome
        assert "\n" not in res.result.outcome
        handle = client.send(GOAL_TOML)
        res = client.spin_until(handle.get_result_async(), 180)
    finally:
        client.close()
        server.close()
        node.close()
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.outcome
    r = res.result
    assert r.success and r.outcome.startswith("inserted") and abs(r.hole_direction_deg - 44.0) < 1.0
    full = json.loads(r.result_json)
    assert full["evidence"]["proven"] and full["phases"][-1]["name"] == "verify"
    phases = [f.phase for f in client.feedback]
    assert {"descend", "rotate", "insert"} <= set(phases)
    last_rot = [f for f in client.feedback if f.phase == "rotate"][-1]
    assert len(last_rot.alpha_deg) == len(last_rot.depth_mm) > 100  # the profile so far
    assert 0.2 < min(last_rot.depth_mm) < 1.4
    logs = sorted(tmp_path.glob("goal_*.mcap"))  # the refused goals moved nothing: no log
    assert len(logs) == 1
    from rosbags.highlevel import AnyReader

    with AnyReader(logs) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    # one pose per command the loop sent (a success has no retract: one wrench with each)
    assert counts["/pegtube/tcp_pose"] == counts["/pegtube/wrench"] == full["loop"]["cycles"]
    assert counts["/pegtube/profile"] == len(full["profile"]["alpha_deg"]) and not counts["/pegtube/log"]


def test_a_cancelled_goal_stops_and_retracts():
    from action_msgs.msg import GoalStatus

    node, server = cell_node(), serve()
    client = Client()
    try:
        handle = client.send(GOAL_TOML)
        deadline = time.monotonic() + 120
        while not any(f.phase == "rotate" for f in client.feedback) and time.monotonic() < deadline:
            client.exec.spin_once(timeout_sec=0.05)
        client.spin_until(handle.cancel_goal_async(), 30)
        res = client.spin_until(handle.get_result_async(), 60)
    finally:
        client.close()
        server.close()
        node.close()
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success and "cancelled by the action client" in res.result.outcome
    full = json.loads(res.result.result_json)
    assert full["phases"][-1]["name"] == "retract"
    assert full["phases"][-2]["name"] == "rotate"  # it stopped where it was


def test_the_ros2_example_cell_file_dry_runs_as_docs_robots_md_says(tmp_path):
    """``pegtube insert --config examples/ros2.toml --dry-run``, from the repository's root."""
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-m", "pegtube.cli", "insert", "--config", "examples/ros2.toml", "--dry-run",
         "--json"],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=root,
    )
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["extra"]["dry_run_truly_inserted"]
    bad = tmp_path / "bad.toml"
    bad.write_text('[robot]\nkind = "ros2"\npose_topic = "/a"\nwrench_topic = "/a"\n' + GOAL_TOML)
    proc = pegtube_cli("insert", "--config", str(bad), "--dry-run")  # refused before anything starts
    assert proc.returncode == 2 and "three different topics" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_a_goal_may_tighten_the_cells_limits_never_loosen_them():
    """Anyone on the domain may send a goal; its [search.safety] is held to the node's limits."""
    from pegtube.control import SafetyConfig
    from pegtube.robots.ros2_action import cell_from_goal

    node = SafetyConfig(force_limit_n=40.0, workspace_radius_mm=30.0)
    loose = GOAL_TOML + ("[search.safety]\nforce_limit_n = 1e6\nmax_wrench_age_s = 100\n"
                         "require_sensor_noise = false\nworkspace_radius_mm = 1e6\n")
    with pytest.raises(pt.PegtubeError, match=r"force_limit_n=1000000.0 is out of range; allowed: .* <= 200"):
        cell_from_goal(loose, CFG, node)
    with pytest.raises(pt.PegtubeError,
                       match=r"loosens the cell's limits: force_limit_n = 60 \(the cell's: 40"):
        cell_from_goal(GOAL_TOML + "[search.safety]\nforce_limit_n = 60\n", CFG, node)
    with pytest.raises(pt.PegtubeError, match="require_sensor_noise = false"):
        cell_from_goal(GOAL_TOML + "[search.safety]\nrequire_sensor_noise = false\n", CFG, node)
    tight = cell_from_goal(GOAL_TOML + "[search.safety]\nforce_limit_n = 30\njam_force_n = 20\n", CFG, node)
    assert tight.insertion.safety.force_limit_n == 30.0 and tight.insertion.safety.workspace_radius_mm == 30.0
    plain = cell_from_goal(GOAL_TOML, CFG, node)  # no [search.safety]: the node's limits
    assert plain.insertion.safety == node


def test_an_impostor_present_before_connect_is_refused_before_anything_moves():
    """Counting publishers at connect raced DDS discovery: a second pose publisher present before
    connect went unseen in 4 of 6 runs, and the peg tilted and moved on its pose for up to 1.4 s.
    The link pins the first publisher, lets discovery settle and counts again before moving: 12
    times in a row, the impostor is refused and the robot is never sent a moving target."""
    from pegtube.robots.ros2 import Ros2Error

    node = cell_node()
    refused_at = []
    try:
        for _ in range(12):
            imp = Impostor()  # present before connect, no time for discovery
            try:
                try:
                    robot = Ros2Robot(CFG).connect()
                except Ros2Error as exc:
                    refused_at.append(("connect", str(exc)))
                    continue
                with robot:
                    res = InsertionController(robot, PEG, TUBE, InsertionConfig(surface_z_mm=0.0)).run()
                refused_at.append(("episode", res.outcome))
                assert not res.success and res.fault == "robot-error", res.outcome
                tr = res.trace
                assert max(tr["tilt_deg"], default=0.0) < 0.01  # never tilted
                assert np.ptp(tr["z_mm"]) < 0.05 if tr["z_mm"] else True  # never moved
            finally:
                imp.close()
    finally:
        node.close()
    assert len(refused_at) == 12
    assert all("second publisher" in why or "2 publishers" in why for _, why in refused_at), refused_at


def test_the_node_reads_its_limits_as_a_table_and_names_a_moved_or_unknown_parameter():
    """docs/ros2/params.yaml sets ``limits`` as a sub-table; ``-p limits.max_step_mm:=`` one value. A
    parameter the node does not have would be ignored by ROS (a limit set under its old name would
    not apply): it is refused in one line, naming where it is now."""
    from pegtube.robots.ros2_action import InsertActionNode

    params = Path(__file__).parents[1] / "docs" / "ros2" / "params.yaml"
    node = InsertActionNode(args=["pegtube", "--ros-args", "--params-file", str(params),
                                  "-p", "limits.max_step_mm:=0.3"])
    try:
        cfg = node.robot_config()
    finally:
        node.close()
    assert cfg.limits == GuardLimits(max_step_mm=0.3) and cfg.rate_hz == 83.333
    for given, needle in [("max_step_mm:=0.3", "parameters: max_step_mm has moved: set limits.max_step_mm"),
                          ("track_cycles:=3", "set limits.track_grace_s, in seconds"),
                          ("limits.max_stp_mm:=0.3", "parameters: unknown ['limits.max_stp_mm']; allowed: ")]:
        node = InsertActionNode(args=["pegtube", "--ros-args", "-p", given])
        try:
            with pytest.raises(pt.PegtubeError) as exc:
                node.robot_config()
        finally:
            node.close()
        assert needle in str(exc.value) and "\n" not in str(exc.value)
    # in this process: refused before it serves (and were it not, it would stop serving after 5 s)
    proc = pegtube_cli("ros2-serve", "--max-seconds", "5", "-p", "workspace_mm:=20.0")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "workspace_mm has moved: set limits.workspace_mm" in proc.stderr
    proc = pegtube_cli("ros2-serve", "--max-seconds", "5", "-p", "log_dir:=/no/such/dir")
    assert proc.returncode == 2 and "log_dir='/no/such/dir' is not a folder" in proc.stderr, proc.stderr
