"""``pegtube check``: connect, hold still, and report whether the link and the sensor can be trusted.

Nothing moves: every cycle commands the pose the robot is at. The report gives the cycle time as
the robot's clock and this PC's clock see it, the pose noise and drift while holding, the F/T
bias and noise, whether the sensor is live (not frozen, not zero-filled, finite, fresh), the sign
convention as far as the tool's weight shows it, and the force budget at the measured cycle.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pegtube.control.config import InsertionConfig
from pegtube.control.robot import Robot
from pegtube.control.safety import ForceBudget


@dataclass
class CheckReport:
    """What the check saw. ``ok`` is False if any problem was found; ``problems`` says which."""

    cycles: int = 0
    period_s: float = math.nan
    robot_dt_s: tuple[float, float] = (math.nan, math.nan)  # median, max of the robot clock's step
    wall_dt_s: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # median, p99, max
    pose_mean: list[float] = field(default_factory=list)
    pose_noise_mm: float = math.nan
    pose_drift_mm: float = math.nan
    force_bias_n: list[float] = field(default_factory=list)
    force_noise_n: list[float] = field(default_factory=list)
    torque_noise_nm: list[float] = field(default_factory=list)
    identical_force_readings: int = 0
    max_wrench_age_s: float = 0.0
    sign_note: str = ""
    budget: str = ""
    link: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        b, n = self.force_bias_n, self.force_noise_n
        rd, wd = (1e3 * v for v in self.robot_dt_s), [1e3 * v for v in self.wall_dt_s]
        r_med, r_max = rd
        out = [f"cycles             {self.cycles} at a configured {1e3 * self.period_s:.1f} ms",
               f"robot clock step   median {r_med:.2f} ms, max {r_max:.2f} ms",
               f"PC clock step      median {wd[0]:.2f} ms, p99 {wd[1]:.2f} ms, max {wd[2]:.2f} ms"]
        if self.pose_mean:
            x, y, z, t, a = self.pose_mean
            out.append(f"pose               ({x:.3f}, {y:.3f}, {z:.3f}) mm, tilt {t:.2f} deg"
                       + (f", azimuth {a:.1f} deg" if t >= 0.01 else " (vertical)"))
            out.append(f"pose while holding noise {1e3 * self.pose_noise_mm:.1f} um, drift "
                       f"{1e3 * self.pose_drift_mm:.1f} um")
        if b:
            out.append(f"F/T bias           ({b[0]:.3f}, {b[1]:.3f}, {b[2]:.3f}) N")
            out.append(f"F/T noise (1 s.d.) ({n[0]:.3f}, {n[1]:.3f}, {n[2]:.3f}) N; longest run of identical "
                       f"readings {self.identical_force_readings}; oldest sample "
                       f"{1e3 * self.max_wrench_age_s:.0f} ms")
        if self.sign_note:
            out.append(f"sign convention    {self.sign_note}")
        if self.budget:
            out.append(self.budget)
        for k, v in self.link.items():
            out.append(f"link: {k:12s} {v}")
        out += [f"note: {m}" for m in self.notes]
        out += [f"PROBLEM: {m}" for m in self.problems]
        out.append("check passed" if self.ok else f"check FAILED ({len(self.problems)} problem(s))")
        return out


def jog_test(robot: Robot, speed_mm_s: float = 2.0, turn_deg_s: float = 2.0) -> list[str]:
    """Move 1 mm up and back, tilt 1 deg toward +x and +y and back; returns the problems found.

    Each move is a slow ramp; at its end the measured pose must be within 0.1 mm / 0.1 deg of the
    command. A correction mode that does not match, or an orientation rule that differs from the
    controller's, shows here at 1 mm and 1 deg instead of in the first search.
    """
    from pegtube.control.safety import axis_angle_deg

    problems: list[str] = []
    p0 = robot.read_pose()
    targets = [("1 mm up", p0.moved(z_mm=p0.z_mm + 1.0)), ("back down", p0),
               ("tilt 1 deg toward +x", p0.moved(tilt_deg=1.0, azimuth_deg=0.0)), ("upright", p0),
               ("tilt 1 deg toward +y", p0.moved(tilt_deg=1.0, azimuth_deg=90.0)), ("upright", p0)]
    for name, tgt in targets:
        cur = robot.read_pose()
        dist = math.dist((cur.x_mm, cur.y_mm, cur.z_mm), (tgt.x_mm, tgt.y_mm, tgt.z_mm))
        n = max(5, math.ceil(max(dist / speed_mm_s, axis_angle_deg(cur, tgt) / turn_deg_s) / robot.period_s))
        for k in range(1, n + 1):
            s = k / n
            robot.command(cur.moved(x_mm=cur.x_mm + s * (tgt.x_mm - cur.x_mm),
                                    y_mm=cur.y_mm + s * (tgt.y_mm - cur.y_mm),
                                    z_mm=cur.z_mm + s * (tgt.z_mm - cur.z_mm),
                                    tilt_deg=cur.tilt_deg + s * (tgt.tilt_deg - cur.tilt_deg),
                                    azimuth_deg=tgt.azimuth_deg if tgt.tilt_deg > 0 else cur.azimuth_deg))
            robot.cycle()
        for _ in range(round(0.3 / robot.period_s)):  # settle
            robot.command(tgt)
            robot.cycle()
        m = robot.read_pose()
        err = math.dist((m.x_mm, m.y_mm, m.z_mm), (tgt.x_mm, tgt.y_mm, tgt.z_mm))
        ang = axis_angle_deg(m, tgt)
        if err > 0.1 or ang > 0.1:
            problems.append(f"jog '{name}': the robot is {err:.3f} mm / {ang:.3f} deg from the command "
                            "(check the correction mode, the orientation rule and vertical_abc_deg / "
                            "vertical_rotvec)")
    return problems


def preflight(robot: Robot, config: InsertionConfig | None = None, seconds: float = 2.0,
              jog: bool = False) -> CheckReport:
    """Hold still for ``seconds`` of robot time and judge what the robot reports (``jog``: move a little)."""
    cfg = config or InsertionConfig()
    rep = CheckReport(period_s=robot.period_s)
    n = max(20, round(seconds / robot.period_s))
    p0 = robot.read_pose()
    t_robot, t_wall, poses, raws, ages, device, seqs = [], [], [], [], [], [], []
    try:
        for _ in range(n):
            robot.command(p0)
            robot.cycle()
            t_wall.append(time.monotonic())
            t_robot.append(float(robot.time_s()))
            p = robot.read_pose()
            poses.append((p.x_mm, p.y_mm, p.z_mm, p.tilt_deg, p.azimuth_deg))
            w = robot.read_wrench(filtered=False)
            raws.append(w.as_array())
            ages.append(w.age_s)
            device.append(w.device_reading())
            seqs.append(w.sequence)
    except Exception as exc:
        rep.problems.append(f"the link failed after {len(t_robot)} cycles: {exc}")
    rep.cycles = len(t_robot)
    if rep.cycles < 5:
        return rep
    dr, dw = np.diff(t_robot), np.diff(t_wall)
    rep.robot_dt_s = (float(np.median(dr)), float(np.max(dr)))
    rep.wall_dt_s = (float(np.median(dw)), float(np.percentile(dw, 99)), float(np.max(dw)))
    if np.any(dr <= 0):
        rep.problems.append("the robot's clock did not advance every cycle")
    if abs(rep.robot_dt_s[0] - robot.period_s) > 0.25 * robot.period_s:
        rep.problems.append(f"the robot's clock steps {1e3 * rep.robot_dt_s[0]:.2f} ms per cycle, configured "
                            f"{1e3 * robot.period_s:.2f} ms")
    P = np.array(poses)
    if not np.all(np.isfinite(P)):
        rep.problems.append("the pose is not finite")
    else:
        rep.pose_mean = [float(v) for v in P.mean(axis=0)]
        xyz = P[:, :3]
        rep.pose_noise_mm = float(np.max(xyz.std(axis=0)))
        rep.pose_drift_mm = float(np.max(np.ptp(xyz, axis=0)))
        if rep.pose_drift_mm > 0.2:
            rep.problems.append(f"the robot drifted {rep.pose_drift_mm:.3f} mm while holding")
    W = np.array(raws)
    if not np.all(np.isfinite(W)):
        rep.problems.append("the F/T reading is not finite (NaN or inf)")
        return rep
    rep.force_bias_n = [float(v) for v in np.median(W[:, :3], axis=0)]
    rep.force_noise_n = [float(v) for v in W[:, :3].std(axis=0)]
    rep.torque_noise_nm = [float(v) for v in W[:, 3:].std(axis=0)]
    # live or frozen is judged on what the device sent (an RDT box's counts), not on the values
    # rotated into the base frame, whose rounding differs from cycle to cycle
    same = run = 1
    for (a, sa), (b, sb) in itertools.pairwise(zip(device, seqs, strict=True)):
        if sb is not None and sb == sa:
            continue  # the same sample read twice: not a new identical one
        run = run + 1 if a == b else 1
        same = max(same, run)
    rep.identical_force_readings = same
    rep.max_wrench_age_s = float(max(ages))
    if len(set(device)) <= 1:
        rep.problems.append("the F/T sensor shows no noise at all: its readings never changed in "
                            f"{len(device)} cycles (frozen, disconnected or zero-filled)")
    elif same >= cfg.safety.frozen_samples:
        rep.notes.append(f"{same} identical F/T readings in a row: the sensor may update slower than the "
                         f"robot cycle; frozen_samples = {cfg.safety.frozen_samples} would stop the robot")
        rep.problems.append("the F/T repeats its readings (frozen-sensor check would trip)")
    if rep.max_wrench_age_s > cfg.safety.max_wrench_age_s:
        rep.problems.append(f"F/T samples up to {1e3 * rep.max_wrench_age_s:.0f} ms old (allowed "
                            f"{1e3 * cfg.safety.max_wrench_age_s:.0f} ms)")
    fz = rep.force_bias_n[2]
    if fz < -0.5:
        rep.sign_note = (f"Fz = {fz:.2f} N with nothing touching: the tool's weight pulls down, as pegtube "
                         "expects (force on the tool, z up); it is tared before each descent")
    elif fz > 0.5:
        rep.sign_note = (f"Fz = +{fz:.2f} N with nothing touching: either the sign is flipped (force_sign) "
                         "or the sensor was tared under a load; press the tool up by hand: Fz must rise")
        rep.notes.append("check the force sign before the first insertion")
    else:
        rep.sign_note = ("the sensor reads about 0 N (already tared): the sign cannot be told from the "
                         "weight; press the tool up by hand and watch Fz rise")
    if float(np.linalg.norm(rep.force_bias_n)) > cfg.safety.max_bias_n:
        rep.problems.append(f"F/T bias {np.linalg.norm(rep.force_bias_n):.1f} N exceeds max_bias_n = "
                            f"{cfg.safety.max_bias_n:g} N: a wrong scaling (counts per unit) or other units")
    if max(rep.force_noise_n) > cfg.safety.max_noise_n:
        rep.problems.append(f"F/T noise {max(rep.force_noise_n):.2f} N (1 s.d.) at rest exceeds "
                            f"max_noise_n = {cfg.safety.max_noise_n:g} N: a wrong scaling (counts per unit), "
                            "a broken gauge or interference")
    budget = ForceBudget.of(cfg, robot.period_s)
    rep.budget = budget.describe()
    if cfg.descent_speed_mm_s > budget.contact_speed_mm_s:
        rep.problems.append(f"descent_speed_mm_s = {cfg.descent_speed_mm_s:g} exceeds the force budget at "
                            "this cycle")
    if jog and not rep.problems:
        try:
            jp = jog_test(robot)
        except Exception as exc:
            jp = [f"the jog failed: {exc}"]
        rep.problems += jp
        if not jp:
            rep.notes.append("jog: the robot followed 1 mm up and 1 deg tilts about x and y")
    sensor = getattr(robot, "sensor", None)
    if sensor is not None:  # an external F/T sensor
        st = sensor.stats
        rep.link["ft"] = f"{sensor.cfg.kind} at {sensor.cfg.host}:{sensor.cfg.port}, {st.calibration}"
        rep.link["ft rate"] = f"{st.rate_measured_hz:.0f} samples/s (configured {sensor.cfg.rate_hz:g})"
        rep.link["ft lost"] = (f"{st.lost} (largest gap {st.largest_gap}), wrong size {st.wrong_size}, "
                               f"sequence restarts {st.restarts}")
        if st.calibration_checked:
            rep.link["ft scaling"] = st.calibration_checked
    stats = getattr(robot, "stats", None)
    if stats is not None:
        for k in ("period_measured_s", "ipoc_step", "controller_version", "foreign", "malformed", "stale",
                  "skipped", "delay_start", "delay_now"):
            if hasattr(stats, k):
                v = getattr(stats, k)
                rep.link[k] = f"{1e3 * v:.2f} ms" if k == "period_measured_s" else v
        for w in getattr(stats, "warnings", []):
            rep.notes.append(w)
        for level, msg in getattr(stats, "messages", []):
            rep.notes.append(f"controller {level}: {msg}")
    return rep
