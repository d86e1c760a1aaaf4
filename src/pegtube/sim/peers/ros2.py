"""A ROS 2 node that plays the robot: the simulated cell driven from the target topic.

It publishes what a driver with a Cartesian controller publishes (the TCP pose as
``PoseStamped``, the F/T as ``WrenchStamped``) and follows ``PoseStamped`` targets. With
``lockstep`` (dry runs and tests) the cell steps one control period per target received and
publishes the state at once, stamped with the cell's clock, so that an episode through ROS 2 is the
same episode as the simulator driven directly; before the first target it repeats the initial
state (same stamp) so that subscribers can connect. Without ``lockstep`` it steps on its own clock,
as a real driver does: a thread that keeps the period (an rclpy timer fires when the executor
gets to it, milliseconds late), while the executor takes the targets. Run at real-time priority
(``python -m pegtube.sim.serve --rt-priority``) its sleep ends within a fraction of a millisecond.

Run alone (a separate process, as a driver would be)::

    python -m pegtube.sim.peers.ros2 --offset -7.53 -7.2 [--seed 0] [--max-seconds 120]
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Any

import numpy as np

from pegtube.robots.ros2 import (
    Ros2Config,
    fill_pose_msg,
    qos,
    require_rclpy,
    set_stamp,
    tcp_rotation,
    tool_pose_from_msg,
)
from pegtube.sim.peers._clock import OwnClock

#: the cell's clock starts here on the wire (a stamp of 0 reads as "never set" to some tools)
STAMP_EPOCH_S = 1000.0


class Ros2CellNode:
    """Publish ``backend``'s pose and wrench on ``cfg``'s topics; follow its target topic.

    Args:
        backend: a :class:`pegtube.control.Robot` (the simulated cell).
        cfg: the topics and frames (the same configuration as the adapter's).
        lockstep: step once per target (see the module doc).
        wrench_frame: ``"base"`` or ``"tool"`` (published in ``cfg.tool_frame``, rotated).
        freeze_wrench_after_s: from this robot time on, the wrench keeps its old stamp and values
            (a sensor driver that died): for the tests of stale data.
        nan_wrench_after_s: from this robot time on, the wrench is NaN (a broken sensor channel).
    """

    def __init__(
        self,
        backend: Any,
        cfg: Ros2Config | None = None,
        *,
        lockstep: bool = True,
        wrench_frame: str = "base",
        freeze_wrench_after_s: float | None = None,
        nan_wrench_after_s: float | None = None,
        node_name: str = "pegtube_cell",
    ) -> None:
        rclpy = require_rclpy()
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from scipy.spatial.transform import Rotation

        self.backend, self.cfg = backend, cfg or Ros2Config()
        self.lockstep, self.wrench_frame = lockstep, wrench_frame
        self.freeze_after = freeze_wrench_after_s
        self.nan_after = nan_wrench_after_s
        self._R_vert = np.asarray(Rotation.from_quat(list(self.cfg.vertical_quat_xyzw)).as_matrix())
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, args=[])
        self.node = rclpy.create_node(node_name, context=self._ctx)
        self._exec = SingleThreadedExecutor(context=self._ctx)
        self._exec.add_node(self.node)
        self._PoseStamped, self._WrenchStamped = PoseStamped, WrenchStamped
        self._pose_pub = self.node.create_publisher(PoseStamped, self.cfg.pose_topic, qos(self.cfg))
        self._wrench_pub = self.node.create_publisher(WrenchStamped, self.cfg.wrench_topic, qos(self.cfg))
        self.node.create_subscription(PoseStamped, self.cfg.target_topic, self._on_target, qos(self.cfg))
        self.targets = 0
        self._frozen: Any = None
        self._idle = self.node.create_timer(0.05, self._publish_state) if lockstep else None
        self._lock = threading.Lock()  # the cell is stepped by the clock and commanded by the executor
        self.clock = OwnClock(float(backend.period_s))  # its own late states and physics steps
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._clock: threading.Thread | None = None
        self.error: BaseException | None = None

    def _on_target(self, msg: Any) -> None:
        try:
            if self._idle is not None:
                self._idle.cancel()
                self._idle = None
            with self._lock:
                self.backend.command(tool_pose_from_msg(msg.pose, self._R_vert))
            self.targets += 1
            if self.lockstep:
                self._step()
        except Exception as exc:  # the cell refused: the adapter sees the pose stop coming
            self.error = exc
            self._stop.set()

    def _step(self) -> float:
        """One period of the cell, then its state published; the physics' time [s]."""
        with self._lock:
            step_s = self.clock.cycle(self.backend)
            self._publish_state()
        return step_s

    def _run_clock(self) -> None:
        """The driver's own clock: one step every period, whatever the subscribers do."""
        period = float(self.backend.period_s)
        nxt = time.perf_counter() + period
        try:
            while not self._stop.is_set() and self._ctx.ok():
                # a sleep, not a spin: a thread spinning in Python holds the interpreter lock, and
                # the executor's thread, which takes the targets, waited for it in 5 ms slices: the
                # state then went out up to 9 ms late (1.6-2.4 periods between two of them)
                time.sleep(max(0.0, nxt - time.perf_counter()))
                step_s = self._step()
                self.clock.sent(nxt, time.perf_counter(), step_s)
                nxt = max(nxt + period, time.perf_counter() - 0.5 * period)
        except Exception as exc:  # the cell refused: the adapter sees the pose stop coming
            self.error = exc
            self._stop.set()

    def _publish_state(self) -> None:
        t = STAMP_EPOCH_S + self.backend.time_s()
        p = self.backend.read_pose()
        w = self.backend.read_wrench(filtered=True)
        wm = self._WrenchStamped()
        f, tq = np.array(w.force_n), np.array(w.torque_nm)
        if self.nan_after is not None and self.backend.time_s() >= self.nan_after:
            f = np.full(3, np.nan)
        wm.header.frame_id = self.cfg.base_frame
        if self.wrench_frame == "tool":
            msg = self._PoseStamped()
            fill_pose_msg(msg.pose, p, self._R_vert)
            R = tcp_rotation(msg.pose)
            f, tq = R.T @ f, R.T @ tq
            wm.header.frame_id = self.cfg.tool_frame
        set_stamp(wm.header, t)
        wm.wrench.force.x, wm.wrench.force.y, wm.wrench.force.z = (float(v) for v in f)
        wm.wrench.torque.x, wm.wrench.torque.y, wm.wrench.torque.z = (float(v) for v in tq)
        if self.freeze_after is not None and self.backend.time_s() >= self.freeze_after:
            if self._frozen is None:
                self._frozen = wm  # the sensor driver died: the same message from now on
            wm = self._frozen
        self._wrench_pub.publish(wm)
        pm = self._PoseStamped()
        pm.header.frame_id = self.cfg.base_frame
        set_stamp(pm.header, t)
        fill_pose_msg(pm.pose, p, self._R_vert)
        self._pose_pub.publish(pm)

    # --- running ---------------------------------------------------------------------------------
    def spin(self, max_seconds: float = 600.0) -> None:
        """Serve from this thread until :meth:`stop`, an error, or ``max_seconds``."""
        deadline = time.monotonic() + max_seconds
        self._start_clock()
        while not self._stop.is_set() and time.monotonic() < deadline and self._ctx.ok():
            self._exec.spin_once(timeout_sec=0.05)

    def start(self, max_seconds: float = 600.0) -> Ros2CellNode:
        self._thread = threading.Thread(target=self.spin, args=(max_seconds,), name="ros2-cell", daemon=True)
        self._thread.start()
        self._start_clock()
        return self

    def _start_clock(self) -> None:
        if not self.lockstep and self._clock is None:
            self._clock = threading.Thread(target=self._run_clock, name="ros2-cell-clock", daemon=True)
            self._clock.start()

    def stop(self) -> None:
        self._stop.set()
        for t in (self._thread, self._clock):
            if t is not None:
                t.join(timeout=5.0)
        self._exec.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._ctx.ok():
            self._ctx.shutdown()


def main(argv: list[str] | None = None) -> int:
    import pegtube as pt
    from pegtube.sim import CellConfig, SimCell
    from pegtube.sim.scene import DRY_RUN_OFFSET_MM, DRY_RUN_START_Z_MM

    ap = argparse.ArgumentParser(
        prog="python -m pegtube.sim.peers.ros2",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--peg-radius", type=float, default=9.42)
    ap.add_argument("--inner-radius", type=float, default=9.70)
    ap.add_argument("--outer-radius", type=float, default=12.65)
    ap.add_argument("--offset", type=float, nargs=2, default=DRY_RUN_OFFSET_MM, metavar=("CX", "CY"))
    ap.add_argument("--start-z", type=float, default=DRY_RUN_START_Z_MM,
                    help="start height above the tube top [mm]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wrench-frame", choices=("base", "tool"), default="base")
    ap.add_argument(
        "--freeze-wrench-after", type=float, help="robot time [s] after which the wrench is stale"
    )
    ap.add_argument("--nan-wrench-after", type=float, help="robot time [s] after which the wrench is NaN")
    ap.add_argument("--realtime", action="store_true", help="step on a wall-clock timer, not per target")
    ap.add_argument(
        "--max-seconds", type=float, default=300.0, help="exit after this long (a test's deadline)"
    )
    a = ap.parse_args(argv)
    cell = SimCell(
        pt.Peg(a.peg_radius),
        pt.Tube(a.inner_radius, a.outer_radius),
        (a.offset[0], a.offset[1], a.start_z),
        CellConfig(),
        seed=a.seed,
    )
    node = Ros2CellNode(
        cell,
        lockstep=not a.realtime,
        wrench_frame=a.wrench_frame,
        freeze_wrench_after_s=a.freeze_wrench_after,
        nan_wrench_after_s=a.nan_wrench_after,
    )
    print("ros2 cell node ready", flush=True)
    try:
        node.spin(a.max_seconds)
    finally:
        node.stop()
    if node.error is not None:
        print(f"ros2 cell node: {node.error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
