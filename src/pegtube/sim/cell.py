"""The simulated robot cell: MuJoCo physics behind the :class:`pegtube.control.Robot` protocol.

The imperfections of the paper's setup are parameters of :class:`Imperfections`. The defaults
are the paper's values (Sec. IV-A, IV-C) and each can be switched off:

* F/T noise: Gaussian with 1 sigma 0.05 N, so the paper's "+-0.15 N" is 3 sigma, and 1/16 N
  resolution. The DAQ samples at the physics rate (1 kHz) and runs the real-time 4th-order
  Butterworth low-pass at 40 Hz (group delay ~10 ms, the lag the paper saw). The controller reads
  the latest raw and filtered samples at 83.33 Hz. A 40 Hz Butterworth run *at* 83.33 Hz would
  sit at 0.96 of Nyquist: it would barely filter and would show no lag.
* Repeatability: the robot is not where it believes. A hidden position error, uniform in a
  0.1 mm ball at the start plus a slow drift, moves the flange without showing in the
  forward kinematics.
* Gripper compliance: lateral springs between flange and peg, unseen by the kinematics.
* Tube top not flat: a tilt of the tube and a height scatter of the ring pieces.
* Friction between peg and tube (Coulomb, elliptic cone).

Injected faults (:class:`pegtube.sim.faults.Faults`, off by default) are a parameter of the cell
too: the physical ones (F/T offset, drift, an untared tool weight, a tube absent or moved) act
here, the sensor and robot ones through :class:`pegtube.sim.faults.FaultyRobot`. Whatever the
controller reads, the cell records the true force at the sensor's mount after every physics step
(:attr:`SimCell.peak_true_force_n`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from pegtube.control.robot import RobotError, ToolPose, Wrench
from pegtube.errors import PegtubeError, check_number
from pegtube.filters import butter_lowpass_sos, sosfilt_block
from pegtube.geometry import Peg, Tube
from pegtube.sim.faults import Faults
from pegtube.sim.gl import mujoco_module
from pegtube.sim.scene import MAX_START_MM, SceneConfig, build_mjcf
from pegtube.units import deg_from_rad, m_from_mm, mm_from_m, rad_from_deg

mujoco = mujoco_module()

PHYSICS_DT_S = 0.001
CONTROL_PERIOD_S = 0.012  # 83.33 Hz: the paper's F/T sampling and a KUKA RSI cycle
_NOISE_SCALE = np.array([1.0, 1.0, 1.0, 0.01, 0.01, 0.01])  # torques in N m: 1 cm lever
#: a contact deeper than this [m] is the collider's phantom, not physics (real ones here: < 10 um)
PHANTOM_DEPTH_M = 5e-4
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class Imperfections:
    """Sensor and robot imperfections (paper defaults). ``Imperfections.ideal()`` turns all off.

    Friction is not here. It is a property of the contact and stays as configured.
    """

    force_noise_n: float = 0.05  # 1 sigma; 3 sigma = the paper's +-0.15 N
    force_resolution_n: float = 1.0 / 16.0
    filter_cutoff_hz: float | None = 40.0  # 4th-order Butterworth; None = unfiltered
    repeatability_mm: float = 0.1
    drift_mm: float = 0.01  # 1 sigma of the slow part of the positioning error
    drift_time_s: float = 2.0
    compliance_n_per_mm: float | None = 50.0  # lateral gripper stiffness; None = rigid
    tube_tilt_deg: float = 0.05
    flatness_mm: float = 0.002

    @classmethod
    def ideal(cls) -> Imperfections:
        return cls(0.0, 0.0, None, 0.0, 0.0, 2.0, None, 0.0, 0.0)


@dataclass(frozen=True)
class Grasp:
    """How the gripper holds the peg, relative to the nominal tool point; the controller assumes
    the peg axis is the tool axis and its bottom-cap centre the tool point (a perfect grasp).

    Attributes:
        tilt_deg: the peg axis's tilt from the tool axis [deg], 0-10.
        tilt_azimuth_deg: the direction of that tilt in the tool frame [deg].
        offset_mm: the bottom-cap centre's offset from the tool point, (x, y) in the tool frame [mm],
            at most 2 mm.
    """

    tilt_deg: float = 0.0
    tilt_azimuth_deg: float = 0.0
    offset_mm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_number("grasp tilt_deg", self.tilt_deg, lo=0.0, hi=10.0)
        check_number("grasp tilt_azimuth_deg", self.tilt_azimuth_deg)
        if len(self.offset_mm) != 2:
            raise PegtubeError(f"grasp offset_mm={self.offset_mm!r}: allowed (x, y) in mm")
        for v in self.offset_mm:
            check_number("grasp offset_mm", v, lo=-2.0, hi=2.0)


@dataclass(frozen=True)
class CellConfig:
    """Everything that defines a simulated cell apart from the parts and the start pose."""

    friction: float = 0.3
    imperfections: Imperfections = field(default_factory=Imperfections)
    segments: int = 128
    reflected_mass_kg: float = 1.0
    servo_kp_n_per_mm: float = 200.0
    rolling: bool = True  # wrist counter-spins so the peg rolls on the edge (False: it scrubs)
    faults: Faults = field(default_factory=Faults)
    grasp: Grasp = field(default_factory=Grasp)  # how the peg is held (the controller assumes perfectly)

    def ideal(self) -> CellConfig:
        """The same cell with every imperfection off (friction kept)."""
        return replace(self, imperfections=Imperfections.ideal())




class SimulationError(RobotError):
    """The physics became unstable (non-finite state or MuJoCo's bad-acceleration warning)."""


class SimCell:
    """A simulated KUKA-like cell. Implements :class:`pegtube.control.Robot`.

    Args:
        peg, tube: the parts. The tube's axis is the world z axis, its top face z = 0.
        start_mm: initial tool position (x, y, z) [mm] in the robot base frame (= world).
        config: the cell.
        seed: the only source of randomness (noise, repeatability, flatness).

    Raises:
        PegtubeError: on a start position that is not finite or beyond the simulated reach.
    """

    #: the cell's clock waits for the controller: work between cycles costs no robot time
    simulated_time = True

    def __init__(self, peg: Peg, tube: Tube, start_mm: tuple[float, float, float],
                 config: CellConfig | None = None, seed: int = 0) -> None:
        self.peg, self.tube = peg, tube
        self.config = cfg = config or CellConfig()
        imp = cfg.imperfections
        _check_start(start_mm, tube)
        self.rng = np.random.default_rng(seed)
        tilt_az = float(self.rng.uniform(0.0, 360.0))
        scene = SceneConfig(segments=cfg.segments, friction=cfg.friction,
                            tube_tilt_deg=imp.tube_tilt_deg, tube_tilt_azimuth_deg=tilt_az,
                            flatness_mm=imp.flatness_mm, flatness_seed=int(self.rng.integers(2**31)),
                            compliance_n_per_mm=imp.compliance_n_per_mm,
                            reflected_mass_kg=cfg.reflected_mass_kg,
                            servo_kp_n_per_mm=cfg.servo_kp_n_per_mm,
                            tube_present=not cfg.faults.tube_absent,
                            grasp_tilt_deg=cfg.grasp.tilt_deg,
                            grasp_tilt_azimuth_deg=cfg.grasp.tilt_azimuth_deg,
                            grasp_offset_mm=cfg.grasp.offset_mm)
        warm_up()  # the first cycle must not load a kernel: a peer playing a controller keeps time
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(peg, tube, scene))
        #: the F/T site's height above the tool point (the peg's nominal cap centre) [m]: the
        #: robot link reports moments about the tool point, like a UR's TCP wrench
        self._lever_m = m_from_mm(scene.peg_length_mm)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = {j: m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                      for j in ("x", "y", "z", "azimuth", "tilt", "spin")}
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ft")
        self._peg_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "peg")
        self._cap = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "cap")  # the peg's true cap centre
        fadr = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")]
        tadr = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")]
        self._fadr, self._tadr = fadr, tadr
        self._substeps = round(CONTROL_PERIOD_S / m.opt.timestep)
        self._state = np.empty(mujoco.mj_stateSize(m, _STATE))  # before each step, to redo one
        # hidden positioning error: a fixed part in a ball of the repeatability, plus a slow drift
        v = self.rng.normal(size=3)
        self._err_fixed = imp.repeatability_mm * self.rng.uniform() ** (1 / 3) * v / np.linalg.norm(v)
        self._err_drift = np.zeros(3)
        x, y, z = start_mm
        self._target = np.array([x, y, z], float)
        self._az_rad = 0.0
        self._tilt_rad = 0.0
        phys = self._target + self._err()
        self.data.qpos[self._qadr["x"]] = m_from_mm(phys[0])
        self.data.qpos[self._qadr["y"]] = m_from_mm(phys[1])
        self.data.qpos[self._qadr["z"]] = m_from_mm(phys[2])
        self._apply_ctrl()
        mujoco.mj_forward(m, self.data)
        # tare the F/T sensor in free air, like a real one, before anything touches
        for _ in range(200):
            mujoco.mj_step(m, self.data)
        self._weight = self._sensor_world()  # what the physics reads in free air: the tool's weight
        # a tared sensor subtracts it; with the tool-gravity fault the controller must tare itself
        self._tare = np.zeros(6) if cfg.faults.tool_gravity else self._weight.copy()
        lever = self.data.site_xmat[self._site].reshape(3, 3)[:, 2] * self._lever_m
        self._tare_tcp = self._tare.copy()
        self._tare_tcp[3:] += np.cross(lever, self._tare[:3])
        self._mocap0 = self.data.mocap_pos[0].copy()
        self._tube_shifted = False
        self.tube_shift_skipped = False  # the tube-moved fault found the peg in the bore
        self.peak_true_force_n = 0.0
        #: the largest true force of the last control period [N]
        self.cycle_true_force_n = 0.0
        self.unstable = False
        self.data.time = 0.0
        self._t = 0.0
        # real-time filter state
        self._sos = None
        if imp.filter_cutoff_hz is not None:
            self._sos = butter_lowpass_sos(4, imp.filter_cutoff_hz, 1.0 / m.opt.timestep)
            self._zi = np.zeros((self._sos.shape[0], 2, 6))
        self._raw = np.zeros(6)
        self._filt = np.zeros(6)
        self._sensor_block: np.ndarray | None = np.zeros((self._substeps, 6))
        self._block_src: tuple[np.ndarray, np.ndarray] = (np.zeros((self._substeps, 3, 3)),
                                                           np.zeros((self._substeps, 6)))
        self._cycles = 0
        self.max_penetration_mm = 0.0
        self.phantom_steps = 0  # physics steps redone without multi-contact CCD (see _redo_step)
        self.physics_wall_s = 0.0  # wall time spent inside mj_step (for the benchmark)

    # --- truth, for evaluation only (the controller never calls these) -----------------------
    def true_tcp_mm(self) -> np.ndarray:
        """Actual position of the peg's bottom-cap centre in the world [mm]."""
        g = self.data.site_xpos[self._cap]
        return np.array([mm_from_m(v) for v in g])

    @property
    def start_error_mm(self) -> np.ndarray:
        """The fixed part of the hidden positioning error (the drift starts at zero) [mm]."""
        return np.asarray(self._err_fixed, dtype=float)

    @property
    def position_error_mm(self) -> np.ndarray:
        """The hidden positioning error now (physical minus believed position) [mm], shape (3,)."""
        return self._err()

    def tcp_in_tube_mm(self) -> np.ndarray:
        """The peg's bottom-cap centre in the tube's own frame (axis z, top face z = 0) [mm], (3,).

        The tube may be tilted or moved: this is where the peg is relative to the hole itself.
        """
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, self.data.mocap_quat[0])
        rel = self.data.site_xpos[self._cap] - self.data.mocap_pos[0]
        return np.array([mm_from_m(float(v)) for v in R.reshape(3, 3).T @ rel])

    def sensor_block(self) -> tuple[int, np.ndarray]:
        """(cycle count, the last cycle's wrench on the tool at every physics step (n, 6)).

        In the F/T site's frame [N, N m], no noise, no filter: the source of an external sensor
        model (an RDT emulator), which samples it at its own rate and adds its own noise.
        """
        if self._sensor_block is None:  # computed on demand: only an external sensor model asks
            R, env = self._block_src
            f_s = np.einsum("nji,nj->ni", R, env[:, :3])  # R^T per step: world to the sensor's frame
            t_s = np.einsum("nji,nj->ni", R, env[:, 3:])
            flt = self.config.faults
            if any(flt.ft_offset_n) or flt.ft_drift_n_per_s:
                f_s = f_s + np.array(flt.ft_offset_n) + np.array([0.0, 0.0, flt.ft_drift_n_per_s * self._t])
            self._sensor_block = np.concatenate([f_s, t_s], axis=1)
        return self._cycles, self._sensor_block

    def sensor_rotation(self) -> np.ndarray:
        """The F/T site's orientation in the world (sensor to base), shape (3, 3)."""
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

    def in_contact(self) -> bool:
        """Whether the peg touches the tube or table now."""
        return bool(self.data.ncon > 0)

    # --- Robot protocol ----------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        return CONTROL_PERIOD_S

    def time_s(self) -> float:
        return self._t

    def read_pose(self) -> ToolPose:
        q = self.data.qpos
        err = self._err()
        tilt, az = deg_from_rad(q[self._qadr["tilt"]]), deg_from_rad(q[self._qadr["azimuth"]])
        if tilt < 0.0:  # the hinge swung past upright: the same axis, leaning the other way
            tilt, az = -tilt, az + 180.0
        return ToolPose(mm_from_m(q[self._qadr["x"]]) - err[0], mm_from_m(q[self._qadr["y"]]) - err[1],
                        mm_from_m(q[self._qadr["z"]]) - err[2], tilt, az % 360.0)

    def read_wrench(self, filtered: bool = True) -> Wrench:
        v = self._filt if (filtered and self._sos is not None) else self._raw
        return Wrench((float(v[0]), float(v[1]), float(v[2])), (float(v[3]), float(v[4]), float(v[5])))

    def command(self, pose: ToolPose) -> None:
        vals = (pose.x_mm, pose.y_mm, pose.z_mm, pose.tilt_deg, pose.azimuth_deg)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"non-finite set-point {pose}")
        self._target = np.array([pose.x_mm, pose.y_mm, pose.z_mm])
        # unwrap the azimuth to the nearest turn, so the wrist never spins back through 360 deg
        want = rad_from_deg(pose.azimuth_deg)
        self._az_rad += (want - self._az_rad + math.pi) % (2 * math.pi) - math.pi
        self._tilt_rad = rad_from_deg(pose.tilt_deg)

    def cycle(self) -> None:
        imp = self.config.imperfections
        n = self._substeps
        d = self.data
        sens = np.empty((n, 6))
        rot = np.empty((n, 9))
        fa, ta, site = self._fadr, self._tadr, self._site
        self._apply_ctrl()  # the set-point holds for the period, like an RSI cycle
        self._move_tube()
        model, step, clock = self.model, mujoco.mj_step, time.perf_counter
        save, state = mujoco.mj_getState, self._state
        wall = 0.0
        for i in range(n):
            t0 = clock()
            save(model, d, state, _STATE)
            step(model, d)
            if d.ncon and d.contact.dist.min() < -PHANTOM_DEPTH_M:
                self._redo_step()
            wall += clock() - t0
            if ta == fa + 3:  # force then torque, adjacent (the scene's order)
                sens[i] = d.sensordata[fa:fa + 6]
            else:
                sens[i, :3] = d.sensordata[fa:fa + 3]
                sens[i, 3:] = d.sensordata[ta:ta + 3]
            rot[i] = d.site_xmat[site]
        self.physics_wall_s += wall
        if not np.all(np.isfinite(d.qpos)) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            self.unstable = True
            raise SimulationError(f"the simulation became unstable at t = {self._t:.3f} s")
        if d.ncon:
            self.max_penetration_mm = max(self.max_penetration_mm, -mm_from_m(float(d.contact.dist.min())))
        self._t += CONTROL_PERIOD_S
        R = rot.reshape(n, 3, 3)
        block = np.concatenate([np.einsum("nij,nj->ni", R, sens[:, :3]),
                                np.einsum("nij,nj->ni", R, sens[:, 3:])], axis=1)
        # the true force on the tool at the sensor's mount, every physics step (1 kHz)
        self.cycle_true_force_n = float(np.max(np.linalg.norm((self._weight - block)[:, :3], axis=1)))
        self.peak_true_force_n = max(self.peak_true_force_n, self.cycle_true_force_n)
        # the moments moved from the F/T site down to the tool point: M_tcp = M_site + lever x F
        tcp = block.copy()
        tcp[:, 3:] += np.cross(R[:, :, 2] * self._lever_m, block[:, :3])
        # the DAQ samples every physics step (1 kHz): noise, resolution, real-time low-pass;
        # the controller reads the latest raw and filtered samples once per period (83.33 Hz)
        raw = self._tare_tcp - tcp  # the environment's wrench on the tool (and the weight, untared)
        flt = self.config.faults
        if any(flt.ft_offset_n) or flt.ft_drift_n_per_s:
            off = np.array(flt.ft_offset_n) + np.array([0.0, 0.0, flt.ft_drift_n_per_s * self._t])
            raw = raw.copy()
            raw[:, :3] += np.einsum("nij,j->ni", R, off)  # gauge offsets turn with the sensor
        if imp.force_noise_n:
            raw = raw + self.rng.normal(0.0, imp.force_noise_n, raw.shape) * _NOISE_SCALE
        if imp.force_resolution_n:
            q = imp.force_resolution_n * _NOISE_SCALE
            raw = np.round(raw / q) * q
        self._raw = raw[-1]
        # what a gauge between flange and gripper reads, in the sensor's own frame and before the
        # DAQ's noise: the source of an external F/T sensor (pegtube.sensors)
        self._block_src = (R, self._tare - block)  # (n, 6), every physics step of the cycle
        self._sensor_block = None
        self._cycles += 1
        if self._sos is not None:
            self._filt = sosfilt_block(self._sos, raw, self._zi)
        else:
            self._filt = raw[-1]
        if imp.drift_mm:
            a = math.exp(-CONTROL_PERIOD_S / imp.drift_time_s)
            self._err_drift = a * self._err_drift + math.sqrt(1 - a * a) * self.rng.normal(0, imp.drift_mm, 3)

    def _redo_step(self) -> None:
        """Redo the last physics step with single-contact CCD: its contacts held a phantom.

        MuJoCo's multi-contact CCD (4.0.1) can put an edge contact of the peg's cylinder on the
        wrong face of a tube piece, with a depth of the piece's size: measured 12.3 mm at the
        outer edge of the paper's tube, which threw the peg up at 0.2 m/s with 420 N at the
        sensor in one step (cf. google-deepmind/mujoco_warp#1651, "edge contact can be on the
        wrong face"). The same step without multi-contact CCD finds the real contact (1.3 um).
        """
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, self._state, _STATE)
        flags = m.opt.disableflags
        m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_MULTICCD
        try:
            mujoco.mj_step(m, d)
        finally:
            m.opt.disableflags = flags
        self.phantom_steps += 1
        if d.ncon and d.contact.dist.min() < -PHANTOM_DEPTH_M:
            self.unstable = True
            raise SimulationError(f"a contact {-mm_from_m(float(d.contact.dist.min())):.3f} mm deep at "
                                  f"t = {self._t:.3f} s, with and without multi-contact CCD")

    def stop(self) -> None:
        p = self.read_pose()
        self.command(p)

    def _move_tube(self) -> None:
        f = self.config.faults
        if not self._tube_shifted and any(f.tube_shift_mm) and self._t >= f.tube_shift_at_s:
            self._tube_shifted = True
            x, y, z = self.tcp_in_tube_mm()
            if z < 0.0 and math.hypot(x, y) < self.tube.inner_radius_mm:
                # the peg is already in the bore: a knock cannot move the tube without the peg
                # (teleporting the wall into it would be an impact no controller can answer)
                self.tube_shift_skipped = True
                return
            self.data.mocap_pos[0] = self._mocap0 + np.array([m_from_mm(f.tube_shift_mm[0]),
                                                              m_from_mm(f.tube_shift_mm[1]), 0.0])

    # --- internals ---------------------------------------------------------------------------
    def _err(self) -> np.ndarray:
        return np.asarray(self._err_fixed + self._err_drift)

    def _apply_ctrl(self) -> None:
        phys = self._target + self._err()
        self.data.ctrl[0] = m_from_mm(phys[0])
        self.data.ctrl[1] = m_from_mm(phys[1])
        self.data.ctrl[2] = m_from_mm(phys[2])
        self.data.ctrl[3] = self._az_rad
        self.data.ctrl[4] = self._tilt_rad
        # no spin about the tool axis: the rim rolls along the edge instead of scrubbing it
        self.data.ctrl[5] = -self._az_rad if self.config.rolling else 0.0

    def _sensor_world(self) -> np.ndarray:
        R = self.data.site_xmat[self._site].reshape(3, 3)
        f = R @ self.data.sensordata[self._fadr:self._fadr + 3]
        t = R @ self.data.sensordata[self._tadr:self._tadr + 3]
        return np.concatenate([f, t])


_WARM = False


def warm_up() -> None:
    """Load the cell's compiled kernel (the F/T filter) now, not in its first cycle (once per
    process): a peer playing a controller must answer its first command in time."""
    global _WARM
    if not _WARM:
        sos = butter_lowpass_sos(4, 40.0, 1000.0)
        sosfilt_block(sos, np.zeros((2, 6)), np.zeros((sos.shape[0], 2, 6)))
        _WARM = True


def _check_start(start_mm: tuple[float, float, float], tube: Tube) -> None:
    try:
        x, y, z = (float(v) for v in start_mm)
    except (TypeError, ValueError):
        raise PegtubeError(f"start_mm={start_mm!r}: three numbers (x, y, z) [mm] required") from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise PegtubeError(f"start_mm={start_mm!r} is not finite")
    if math.hypot(x, y) > MAX_START_MM or not (-tube.height_mm < z <= MAX_START_MM):
        raise PegtubeError(f"start_mm=({x:g}, {y:g}, {z:g}) is beyond the simulated cell: allowed "
                           f"|(x, y)| <= {MAX_START_MM:g} mm and {-tube.height_mm:g} < z <= "
                           f"{MAX_START_MM:g} mm")
