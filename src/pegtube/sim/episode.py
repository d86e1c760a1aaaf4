"""One simulated episode: a cell, the controller, the truth, optionally a video."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.control import EpisodeResult, InsertionConfig, InsertionController, SearchStrategy
from pegtube.geometry import Peg, Tube, hole_direction_deg
from pegtube.sim.cell import CellConfig, SimCell


def run_episode(peg: Peg, tube: Tube, offset_mm: tuple[float, float], *, tilt_deg: float = 7.5,
                seed: int = 0, cell: CellConfig | None = None,
                insertion: InsertionConfig | None = None, video: str | Path | None = None,
                log: Callable[[str], None] | None = None,
                progress: Callable[[float], None] | None = None,
                strategy: SearchStrategy | None = None) -> EpisodeResult:
    """Simulate one search-and-insert episode with the peg starting above ``offset_mm``.

    Args:
        offset_mm: where the peg starts, relative to the tube axis (the placement error) [mm].
        tilt_deg: search tilt.
        seed: every random draw of the cell (noise, repeatability, tube flatness).
        cell: the cell; default has the paper's imperfections and friction 0.3.
        insertion: the procedure; its tilt is overridden by ``tilt_deg``.
        video: write an MP4 of the episode here (offscreen rendering, MUJOCO_GL=egl).
        log: receives the controller's log lines.
        progress: receives the robot time [s] every simulated second.
        strategy: the search strategy (default: the depth method with ``insertion.method``).
    """
    from dataclasses import replace

    ins = replace(insertion or InsertionConfig(), tilt_deg=tilt_deg)
    start = (float(offset_mm[0]), float(offset_mm[1]), ins.surface_z_mm + ins.approach_height_mm + 1.0)
    sim = SimCell(peg, tube, start, cell, seed=seed)
    robot = sim if video is None and progress is None else _Observed(sim, video, progress)
    ctrl = InsertionController(robot, peg, tube, ins, log=log, strategy=strategy)
    res = ctrl.run()
    if isinstance(robot, _Observed):
        robot.close()
    true = sim.true_tcp_mm()
    # truth at the start: the realised start position (commanded offset + hidden error)
    real = np.array(start[:2]) + sim.start_error_mm[:2]  # where the peg really started
    res.true_offset_mm = [float(real[0]), float(real[1])]
    res.true_hole_direction_deg = float(hole_direction_deg(real))
    res.extra.update({
        "seed": seed, "final_tcp_mm": [float(v) for v in true],
        "final_radial_error_mm": float(math.hypot(true[0], true[1])),
        "max_penetration_mm": sim.max_penetration_mm,
        "physics_wall_s": sim.physics_wall_s,
    })
    if res.success and (true[2] > -0.5 * ins.insert_depth_mm
                        or math.hypot(true[0], true[1]) > tube.inner_radius_mm):
        # the controller believed it; the truth says the peg is not in the hole (e.g. it dropped
        # into the pocket beside the tube, the peg-in-tube trap)
        res.success, res.outcome = False, "the peg did not go into the hole (simulation check)"
    return res


class _Observed:
    """A SimCell wrapper that records video frames and reports progress (same protocol)."""

    def __init__(self, sim: SimCell, video: str | Path | None,
                 progress: Callable[[float], None] | None, fps: int = 20) -> None:
        self.sim, self.progress = sim, progress
        self._next_report = 1.0
        self._frames: list[np.ndarray] = []
        self._video = Path(video) if video is not None else None
        self._renderer = None
        self._every = max(1, round(1.0 / (fps * sim.period_s)))
        self._k = 0
        self._fps = fps
        if self._video is not None:
            import mujoco

            try:
                self._renderer = mujoco.Renderer(sim.model, height=432, width=576)  # H.264: x16
            except Exception as exc:  # no GL context: say so in one line
                from pegtube.errors import PegtubeError

                raise PegtubeError(f"cannot render the video offscreen ({exc}); set MUJOCO_GL=egl "
                                   "(or osmesa) and check that the GL library is installed") from None
            self._cam = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_CAMERA, "side")

    def __getattr__(self, name: str) -> Any:  # the Robot protocol and the rest: pass through
        return getattr(self.sim, name)

    @property
    def period_s(self) -> float:
        return self.sim.period_s

    def cycle(self) -> None:
        self.sim.cycle()
        self._k += 1
        if self._renderer is not None and self._k % self._every == 0:
            self._renderer.update_scene(self.sim.data, camera=self._cam)
            self._frames.append(self._renderer.render().copy())
        if self.progress is not None and self.sim.time_s() >= self._next_report:
            self.progress(self.sim.time_s())
            self._next_report += 1.0

    def close(self) -> None:
        if self._video is not None and self._frames:
            import imageio.v2 as imageio

            self._video.parent.mkdir(parents=True, exist_ok=True)
            imageio.mimwrite(self._video, list[Any](self._frames), fps=self._fps, codec="libx264", quality=7,
                             macro_block_size=8)
        if self._renderer is not None:
            self._renderer.close()
