"""One simulated episode: a cell, the controller, the truth, optionally a video."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.control import EpisodeResult, InsertionConfig, InsertionController, SearchStrategy, Status
from pegtube.control.record import Recorder
from pegtube.errors import PegtubeError
from pegtube.geometry import Peg, Tube, hole_direction_deg
from pegtube.sim.cell import CellConfig, SimCell
from pegtube.sim.faults import FaultyRobot


def run_episode(peg: Peg, tube: Tube, offset_mm: tuple[float, float], *, tilt_deg: float = 7.5,
                seed: int = 0, cell: CellConfig | None = None,
                insertion: InsertionConfig | None = None, video: str | Path | None = None,
                video_fps: int = 20, log: Callable[[str], None] | None = None,
                progress: Callable[[float], None] | None = None,
                strategy: SearchStrategy | None = None, touch_off: bool = False,
                recorder: Recorder | None = None, calibrate_grasp: bool = False) -> EpisodeResult:
    """Simulate one search-and-insert episode with the peg starting above ``offset_mm``.

    Args:
        offset_mm: where the peg starts, relative to the tube axis (the placement error) [mm].
        tilt_deg: search tilt.
        seed: every random draw of the cell (noise, repeatability, tube flatness, faults).
        cell: the cell; default has the paper's imperfections and friction 0.3, no faults.
        insertion: the procedure; its tilt is overridden by ``tilt_deg``, its surface height by
            the cell's (z = 0) unless ``touch_off``. A noiseless cell switches off the
            controller's live-sensor check (``require_sensor_noise``), which cannot apply.
        video: write an MP4 of the episode here (offscreen rendering).
        video_fps: its frames per robot second.
        log: receives the controller's log lines.
        progress: receives the robot time [s] every simulated second.
        strategy: the search strategy (default: the depth method with ``insertion.method``).
        touch_off: let the controller find the surface by touch-off instead of telling it.
        recorder: what every cycle and event is told to (an episode log,
            :class:`pegtube.logs.EpisodeLog`); it is given the true contact force too.
        calibrate_grasp: measure the grasp first on the plate's face beside the hole
            (:meth:`InsertionController.calibrate_grasp`), then run the episode on the robot shown
            as its peg (:class:`pegtube.control.grasp.GraspCorrected`); a plate only. The
            calibration's robot time is ``extra["grasp_calibration_s"]``, not in ``robot_time_s``.

    Returns:
        The controller's result, checked against the simulation's truth: ``success`` only if the
        controller reported it *and* the peg is in the hole. ``extra`` holds
        ``reported_success``, ``truly_inserted``, ``false_success`` (reported but not inserted),
        ``peak_true_force_n`` (the true force at the sensor's mount, every physics step) and more.

    Raises:
        PegtubeError: on a start beyond the simulated cell, or if the physics became unstable.
    """
    from dataclasses import replace

    cell = cell or CellConfig()
    base = insertion or InsertionConfig()
    noisy = cell.imperfections.force_noise_n > 0
    ins = replace(base, tilt_deg=tilt_deg, surface_z_mm=None if touch_off else 0.0,
                  safety=replace(base.safety,
                                 require_sensor_noise=base.safety.require_sensor_noise and noisy))
    approach = 0.0 + ins.approach_height_mm + 1.0
    start = (float(offset_mm[0]), float(offset_mm[1]), approach)
    sim = SimCell(peg, tube, start, cell, seed=seed)
    robot: Any = FaultyRobot(sim, cell.faults, seed) if cell.faults.wraps_robot else sim
    if video is not None or progress is not None:
        robot = _Observed(robot, sim, video, progress, fps=video_fps)
    if recorder is not None:
        recorder.simulated(lambda: sim.cycle_true_force_n)
    if calibrate_grasp:
        ins = replace(ins, grasp_calibration_xy_mm=_calibration_spot(peg, tube, ins, start))
    ctrl = InsertionController(robot, peg, tube, ins, log=log, strategy=strategy, recorder=recorder)
    if isinstance(robot, _Observed):
        robot.status = ctrl.status
    res = ctrl.run()
    if isinstance(robot, _Observed):
        robot.close()
        if robot.video_skipped:
            res.extra["video_skipped"] = robot.video_skipped
    if sim.unstable:
        raise PegtubeError(f"the simulation became unstable (offset {offset_mm}, seed {seed}): the "
                           "inputs are outside what the cell can simulate")
    true = sim.true_tcp_mm()
    in_tube = sim.tcp_in_tube_mm()  # the truth relative to the tube itself (tilted or moved)
    # truth at the start: the realised start position (commanded offset + hidden error)
    # where the peg really started: the commanded start, the robot's hidden error, the grasp's offset
    # (the start pose is vertical: the tool frame's x, y are the base's)
    real = np.array(start[:2]) + sim.start_error_mm[:2]
    if any(cell.grasp.offset_mm):
        real = real + np.array(cell.grasp.offset_mm)
        res.extra["grasp_offset_mm"] = list(cell.grasp.offset_mm)
    res.true_offset_mm = [float(real[0]), float(real[1])]
    res.true_hole_direction_deg = float(hole_direction_deg(real)) if np.hypot(*real) > 1e-9 else None
    radial = float(math.hypot(in_tube[0], in_tube[1]))
    inserted = (not cell.faults.tube_absent and in_tube[2] < -0.5 * ins.insert_depth_mm
                and radial < tube.inner_radius_mm - peg.radius_mm + 0.05)
    reported = bool(res.success)
    res.extra.update({
        "seed": seed, "final_tcp_mm": [float(v) for v in true],
        "start_error_mm": float(np.hypot(*sim.start_error_mm[:2])),  # the robot's hidden one
        "final_radial_error_mm": radial,
        "max_penetration_mm": sim.max_penetration_mm,
        "phantom_steps": sim.phantom_steps,
        "physics_wall_s": sim.physics_wall_s,
        "peak_true_force_n": sim.peak_true_force_n,
        "reported_success": reported, "truly_inserted": bool(inserted),
        "false_success": reported and not inserted,
    })
    if recorder is not None:  # the simulator's truth, for the log's reader
        recorder.note("episode", math.nan, {
            "event": "truth", "true_offset_mm": res.true_offset_mm,
            "true_hole_direction_deg": res.true_hole_direction_deg, "truly_inserted": bool(inserted),
            "peak_true_force_n": sim.peak_true_force_n})
    if sim.tube_shift_skipped:
        res.extra["fault_skipped"] = "tube-shift: the peg was already in the bore"
        res.outcome += " [fault not applied: the peg was in the bore when the tube was to move]"
    if reported and not inserted:
        # the controller believed it; the truth says the peg is not in the hole. This must never
        # happen: it is counted, not hidden, by the campaigns.
        res.success = False
        res.outcome += " [simulation check: the peg is NOT in the hole]"
    return res


def _calibration_spot(peg: Peg, tube: Tube, ins: InsertionConfig,
                      start: tuple[float, float, float]) -> tuple[float, float]:
    """A flat spot of the plate beside the hole for the grasp calibration: clear of the hole
    wherever it is in the prior, the whole tilted rim on the face, 2 mm to spare."""
    if tube.outer_radius_mm is not None:
        raise PegtubeError("calibrate_grasp needs a flat face beside the hole: a plate (a tube's wall "
                           "is too narrow for the tilted rim)")
    reach = ins.prior_radius_mm(peg.radius_mm) + tube.inner_radius_mm + tube.chamfer_mm + peg.radius_mm + 2.0
    return (start[0] + reach, start[1])


#: how far the video's camera is from the peg [m]
FOLLOW_DISTANCE_M = 0.085


class _Observed:
    """A robot wrapper that records video frames of the cell and reports progress (same protocol)."""

    def __init__(self, robot: Any, sim: SimCell, video: str | Path | None,
                 progress: Callable[[float], None] | None, fps: int = 20) -> None:
        self.robot, self.sim, self.progress = robot, sim, progress
        self._next_report = 1.0
        self._frames: list[np.ndarray] = []
        self._video = Path(video) if video is not None else None
        self._renderer = None
        self._every = max(1, round(1.0 / (fps * sim.period_s)))
        self._k = 0
        self._fps = fps
        self.video_skipped: str | None = None
        self.status: Callable[[], Status] | None = None  # the controller's, for the overlay
        if self._video is not None:
            from pegtube.sim import gl

            mujoco = gl.mujoco_module()
            try:
                if gl.rendering_off_reason:
                    raise RuntimeError("rendering is off")
                self._renderer = mujoco.Renderer(sim.model, height=432, width=576)  # H.264: x16
            except Exception as exc:  # no GL context: the episode runs, the video is skipped
                self.video_skipped = (f"no video: cannot render offscreen ({str(exc).splitlines()[0]}); "
                                      "MUJOCO_GL=egl or osmesa needs libEGL or libOSMesa")
                sys.stderr.write(f"pegtube: {self.video_skipped}\n")
                self._video = None
            else:
                # a camera that follows the peg from close by, slightly above the face: the tilt,
                # the turn and the drop into the hole fill the frame (the scene's fixed "side"
                # camera sees the whole table, the peg a few pixels wide)
                self._cam = mujoco.MjvCamera()
                self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
                self._cam.distance = FOLLOW_DISTANCE_M
                self._cam.azimuth, self._cam.elevation = 135.0, -28.0
                self._cam.lookat[:] = self._follow_target()

    def __getattr__(self, name: str) -> Any:  # the Robot protocol and the rest: pass through
        return getattr(self.robot, name)

    @property
    def period_s(self) -> float:
        return self.sim.period_s

    def cycle(self) -> None:
        self.robot.cycle()
        self._k += 1
        if self._renderer is not None and self._k % self._every == 0:
            # smoothed, so that the frame does not jitter with the force loop
            self._cam.lookat[:] = 0.7 * np.asarray(self._cam.lookat) + 0.3 * self._follow_target()
            self._renderer.update_scene(self.sim.data, camera=self._cam)
            self._frames.append(self._overlay(self._renderer.render().copy()))
        if self.progress is not None and self.sim.time_s() >= self._next_report:
            self.progress(self.sim.time_s())
            self._next_report += 1.0

    def _follow_target(self) -> np.ndarray:
        """Where the camera looks [m]: the peg's cap centre, not below the tube's face by more than
        a few millimetres (inside the bore the peg is hidden; the mouth stays in view)."""
        tip = np.asarray(self.sim.true_tcp_mm(), float) * 1e-3
        return np.array([tip[0], tip[1], max(tip[2], -0.004) + 0.004])

    def _overlay(self, frame: np.ndarray) -> np.ndarray:
        """Robot time, phase and the controller's force, written on the frame."""
        from PIL import Image, ImageDraw

        text = f"t {self.sim.time_s():5.2f} s"
        if self.status is not None:
            st = self.status()
            text += f"   {st.phase:<10s} Fz {st.fz_n:5.1f} N"
        img = Image.fromarray(frame)
        draw = ImageDraw.Draw(img)
        draw.rectangle((0, 0, 8 + 7 * len(text), 22), fill=(0, 0, 0))
        draw.text((6, 5), text, fill=(255, 255, 255))
        return np.asarray(img)

    def close(self) -> None:
        if self._video is not None and self._frames:
            import imageio.v2 as imageio

            self._video.parent.mkdir(parents=True, exist_ok=True)
            imageio.mimwrite(self._video, list[Any](self._frames), fps=self._fps, codec="libx264", quality=7,
                             macro_block_size=8)
        if self._renderer is not None:
            self._renderer.close()


class Paced:
    """A robot wrapper whose :meth:`cycle` keeps to the wall clock (one period per period).

    The simulated cell runs faster than real time; a sensor streaming on its own clock (an RDT
    emulator, a ROS node) needs the cell to keep real time, or its samples would lag the
    simulated physics by several cycles.
    """

    #: paced to the wall clock, the cell behaves as a real robot: nothing may stall its loop
    simulated_time = False

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self._next = time.perf_counter()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.robot, name)

    @property
    def period_s(self) -> float:
        return float(self.robot.period_s)

    def cycle(self) -> None:
        self.robot.cycle()
        self._next = max(self._next + self.robot.period_s, time.perf_counter() - self.robot.period_s)
        time.sleep(max(0.0, self._next - time.perf_counter()))
