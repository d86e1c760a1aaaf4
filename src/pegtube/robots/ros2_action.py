"""pegtube's search-and-insert as a ROS 2 action: ``pegtube_interfaces/action/Insert``.

The node (``pegtube ros2-serve``) offers the action ``insert`` (its name is the ``action_name``
parameter). A goal carries the procedure as a cell-file fragment in TOML (``[parts]``, ``[search]``
with ``[search.safety]``, exactly as in a cell file: validated the same way); the robot's topics,
frames and link limits are the node's parameters (every field of
:class:`pegtube.robots.ros2.Ros2Config`, its limits as ``limits.<name>``, from ``--ros-args
--params-file params.yaml`` or ``-p name:=value``), and so are the cell's safety limits
(``safety.<name>``, every field of :class:`pegtube.control.SafetyConfig`). A parameter the node
does not have is refused in one line (ROS would ignore it), naming where a moved one is now.
Anyone on the ROS 2 domain can send a goal, so a goal may only tighten those limits: a
``[search.safety]`` that loosens any of them (a higher force limit, an older sensor sample allowed,
a wider workspace, the live-sensor check off) is refused with one line naming the setting.
docs/robots.md says how to restrict who may call the action at all. One goal runs at a time;
another is rejected while it runs.

Feedback, at about 5 Hz: the phase, the robot time, the force and height now, and the depth
profile of the rotation so far. The result: ``success`` (only with the proof of insertion), the
outcome, the fault class, the hole direction, the robot time, the peak force, and the whole
:class:`pegtube.control.EpisodeResult` as JSON (without the trace). A cancel stops the episode at
the next cycle; the peg is retracted and the goal ends canceled with that outcome.

The episode runs in a worker thread with its own ROS 2 context (the :class:`Ros2Robot`); the
action server's single-threaded executor stays free for cancels while it runs.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import threading
import time
import tomllib
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from pegtube.config_schema import flatten, to_mapping, unflatten
from pegtube.control.config import SafetyConfig
from pegtube.control.robot import RobotError
from pegtube.errors import PegtubeError
from pegtube.robots.guard import LIMITS_MOVED
from pegtube.robots.ros2 import Ros2Config, require_rclpy

FEEDBACK_PERIOD_S = 0.2


class Cancelled(RobotError):
    """The action client cancelled the goal (raised once in the robot's cycle; then it retracts)."""


def cell_from_goal(cell_toml: str, robot: Ros2Config, safety: SafetyConfig | None = None) -> Any:
    """The cell of a goal: its ``[parts]`` and ``[search]`` with the node's robot configuration and
    safety limits, which the goal's ``[search.safety]`` may tighten, never loosen.

    Raises:
        PegtubeError: on a goal that is not a valid cell fragment, or that loosens a limit.
    """
    from pegtube.robots.cellfile import cell_from_mapping

    node = safety or SafetyConfig()
    try:
        data = tomllib.loads(cell_toml)
    except tomllib.TOMLDecodeError as exc:
        raise PegtubeError(f"goal: cell_toml is not valid TOML ({exc})") from None
    if "robot" in data:
        raise PegtubeError(
            "goal: cell_toml must not have a [robot] table: the robot is the node's (its parameters)"
        )
    search = data.setdefault("search", {})
    if not isinstance(search, dict):
        raise PegtubeError("goal: [search] must be a table")
    asked = search.get("safety", {})
    if not isinstance(asked, dict):
        raise PegtubeError("goal: [search.safety] must be a table")
    merged = SafetyConfig.from_mapping({**asdict(node), **asked}, "goal: [search.safety]")
    loose = node.loosened_by(merged)
    if loose:
        raise PegtubeError(f"goal: [search.safety] loosens the cell's limits: {'; '.join(loose)}")
    search["safety"] = asdict(merged)
    data["robot"] = {"kind": "ros2", **to_mapping(robot)}
    return cell_from_mapping(data, "goal")


#: the node's parameters for its :class:`Ros2Config` (sub-tables as dotted names) and their defaults
ROBOT_PARAMETERS: dict[str, Any] = flatten(to_mapping(Ros2Config()))


class InsertActionNode:
    """The action server node. ``robot`` defaults come from the node's parameters."""

    def __init__(
        self, args: list[str] | None = None, node_name: str = "pegtube", action_name: str = "insert"
    ) -> None:
        rclpy = require_rclpy()
        from rclpy.action import ActionServer, CancelResponse, GoalResponse
        from rclpy.executors import SingleThreadedExecutor

        try:
            from pegtube_interfaces.action import Insert
        except ImportError:
            raise PegtubeError(
                "the action type pegtube_interfaces/action/Insert is not built: run "
                "scripts/build_ros2_interfaces.sh (make test does)"
            ) from None
        self._Insert = Insert
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, args=args)
        self.node = rclpy.create_node(node_name, context=self._ctx)
        for name, default in ROBOT_PARAMETERS.items():
            self.node.declare_parameter(name, default)
        for f in fields(SafetyConfig):
            self.node.declare_parameter(f"safety.{f.name}", getattr(SafetyConfig(), f.name))
        self.node.declare_parameter("action_name", action_name)
        # every goal's episode logged in MCAP here ('' none); the node's, never a goal's to set
        self.node.declare_parameter("log_dir", "")
        self._declared = [*ROBOT_PARAMETERS, *(f"safety.{f.name}" for f in fields(SafetyConfig)),
                          "action_name", "log_dir"]
        self._busy = threading.Lock()
        self._server = ActionServer(
            self.node,
            Insert,
            self.node.get_parameter("action_name").value,
            self._execute,
            goal_callback=lambda goal: GoalResponse.REJECT if self._busy.locked() else GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
        )
        self._exec = SingleThreadedExecutor(context=self._ctx)
        self._exec.add_node(self.node)

    def robot_config(self) -> Ros2Config:
        """The node's parameters as a validated :class:`Ros2Config`.

        Raises:
            PegtubeError: a bad value, or a parameter given that the node does not have (ROS
                would ignore it silently: a limit set under its old name would not apply).
        """
        given = getattr(self.node, "_parameter_overrides", {})  # what --ros-args set, declared or not
        extra = sorted(name for name in given if not self.node.has_parameter(name))
        for name in extra:
            if name in LIMITS_MOVED:
                _, new, note = LIMITS_MOVED[name]
                raise PegtubeError(f"parameters: {name} has moved: set limits.{new}{note} (see "
                                   "docs/ros2/params.yaml)")
        if extra:
            raise PegtubeError(f"parameters: unknown {extra}; allowed: {', '.join(self._declared)}")
        kw = {name: self.node.get_parameter(name).value for name in ROBOT_PARAMETERS}
        return Ros2Config.from_mapping(unflatten(kw), "parameters")

    def safety_config(self) -> SafetyConfig:
        """The cell's limits, from the node's ``safety.*`` parameters (validated)."""
        kw = {f.name: self.node.get_parameter(f"safety.{f.name}").value for f in fields(SafetyConfig)}
        return SafetyConfig.from_mapping(kw, "parameters: safety")

    # --- the goal ------------------------------------------------------------------------------
    async def _execute(self, goal_handle: Any) -> Any:
        from rclpy.task import Future

        done: Future = Future(executor=self._exec)
        box: dict[str, Any] = {}

        def work() -> None:
            with self._busy:
                try:
                    box["result"] = self._run(goal_handle)
                except BaseException as exc:  # reported in the result, never lost
                    box["error"] = exc
            done.set_result(True)

        threading.Thread(target=work, name="pegtube-episode", daemon=True).start()
        await done
        result = self._Insert.Result()
        if "error" in box:
            exc = box["error"]
            result.success, result.outcome, result.fault = False, str(exc), "bad-input"
            result.hole_direction_deg = math.nan
            goal_handle.abort()
            return result
        res, cancelled = box["result"]
        result.success = bool(res.success)
        result.outcome = res.outcome
        result.fault = res.fault or ""
        hd = res.hole_direction_deg
        result.hole_direction_deg = float(hd) if hd is not None else math.nan
        result.robot_time_s = float(res.robot_time_s)
        result.peak_force_n = float(res.peak_force_n)
        result.result_json = json.dumps(res.to_dict(with_trace=False), default=str)
        if cancelled:
            goal_handle.canceled()
        elif res.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _run(self, goal_handle: Any) -> tuple[Any, bool]:
        from pegtube.control import InsertionController
        from pegtube.robots.cellfile import open_robot

        cell = cell_from_goal(goal_handle.request.cell_toml, self.robot_config(), self.safety_config())
        from pegtube.control.warmup import prepare

        prepare(cell.peg, cell.tube, cell.insertion)  # before the link connects
        state = {"cancel_raised": False, "next_feedback": 0.0}
        with self._episode_log(cell.peg.radius_mm, cell.robot.base_frame) as log, open_robot(cell) as robot:
            ctrl = InsertionController(
                robot,
                cell.peg,
                cell.tube,
                cell.insertion,
                log=lambda msg: self.node.get_logger().info(msg),
                strategy=cell.make_strategy(),
                recorder=log,
            )

            def on_cycle() -> None:
                if goal_handle.is_cancel_requested and not state["cancel_raised"]:
                    state["cancel_raised"] = True
                    raise Cancelled("cancelled by the action client")
                now = time.monotonic()
                if now < state["next_feedback"]:
                    return
                state["next_feedback"] = now + FEEDBACK_PERIOD_S
                st = ctrl.status()
                fb = self._Insert.Feedback()
                fb.phase = st.phase
                if math.isfinite(st.robot_time_s):
                    fb.robot_time_s, fb.fz_n, fb.z_mm = st.robot_time_s, st.fz_n, st.z_mm
                    fb.alpha_deg, fb.depth_mm = ctrl.rotation_so_far()
                goal_handle.publish_feedback(fb)

            robot.on_cycle = on_cycle  # type: ignore[attr-defined]  # a Ros2Robot (kind = ros2)
            res = ctrl.run()
        if state["cancel_raised"]:
            res.outcome = f"cancelled by the action client ({res.outcome})"
        return res, bool(state["cancel_raised"])

    def log_dir(self) -> Path | None:
        """The ``log_dir`` parameter, checked (None: no logs).

        Raises:
            PegtubeError: a folder that does not exist, or no MCAP libraries.
        """
        value = str(self.node.get_parameter("log_dir").value)
        if not value:
            return None
        from pegtube.logs import logging_available

        d = Path(value)
        if not d.is_dir():
            raise PegtubeError(f"parameters: log_dir={value!r} is not a folder")
        if not logging_available():
            raise PegtubeError("parameters: log_dir needs the MCAP libraries: pip install 'pegtube[logs]'")
        return d

    def _episode_log(self, peg_radius_mm: float, base_frame: str) -> Any:
        """The goal's episode log (opened before the link connects), or none."""
        d = self.log_dir()
        if d is None:
            return contextlib.nullcontext(None)
        from pegtube.logs import EpisodeLog

        path = d / f"goal_{time.strftime('%Y%m%d_%H%M%S')}_{time.monotonic_ns() % 1_000_000:06d}.mcap"
        self.node.get_logger().info(f"logging the episode to {path}")
        return EpisodeLog(path, peg_radius_mm, lossless=False, base_frame=base_frame)

    # --- running ---------------------------------------------------------------------------------
    def spin(self, max_seconds: float | None = None) -> None:
        deadline = math.inf if max_seconds is None else time.monotonic() + max_seconds
        while self._ctx.ok() and time.monotonic() < deadline:
            self._exec.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        self._server.destroy()
        self._exec.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._ctx.ok():
            self._ctx.shutdown()


def main(argv: list[str] | None = None) -> int:
    """``pegtube ros2-serve [--max-seconds S] [--ros-args ...]``."""
    args = list(sys.argv[1:] if argv is None else argv)
    max_seconds = None
    if "--max-seconds" in args:
        i = args.index("--max-seconds")
        max_seconds = float(args[i + 1])
        del args[i : i + 2]
    node = InsertActionNode(args=["pegtube", *args])
    try:
        node.robot_config()  # bad parameters: one line now, not at the first goal
        node.safety_config()
        node.log_dir()
        print(
            f"pegtube action server: {node.node.get_fully_qualified_name()} offers "
            f"{node.node.get_parameter('action_name').value}",
            flush=True,
        )
        node.spin(max_seconds)
    except KeyboardInterrupt:
        pass
    finally:
        node.close()
    return 0


__all__ = ["Cancelled", "InsertActionNode", "cell_from_goal", "main"]
