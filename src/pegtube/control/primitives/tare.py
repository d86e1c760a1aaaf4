"""The F/T calibration in free air: the tare, and the tool's weight at several orientations.

These hold the robot still without the force checks (the force is what is being measured), so
they run on :meth:`pegtube.control.cycle.Cycle.hold_free`, not as set-point generators.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pegtube.control.calibration import GravityModel, Tare, tare_from_samples
from pegtube.control.phase import Phase
from pegtube.control.primitives.move import move_to
from pegtube.control.robot import rot_from_tool

if TYPE_CHECKING:
    from pegtube.control.episode import Episode

PHASE = Phase.TARE


def tare(m: Episode, phase: Phase | None = PHASE) -> Tare:
    """Hold still in free air and take the F/T bias and noise (the force limit is off meanwhile)."""
    c = m.cycle
    if phase is not None:
        c.begin(phase)
    n = max(8, round(m.cfg.tare_time_s / c.period_s))
    raw, filt, device = [], [], []
    for _ in range(n):
        c.hold_free()
        w = c.robot.read_wrench(filtered=False)
        raw.append(w.as_array())
        device.append(w.device_reading())
        filt.append(c.robot.read_wrench(filtered=True).as_array())
    t = tare_from_samples(np.array(raw), np.array(filt), m.cfg.safety, device)
    c.tare, c.tare_pose = t, c.last
    c.frozen.armed = c.frozen_armed(t)
    c.spikes.reset(np.zeros(6))  # in free air, the tared reading is zero
    c.res.calibration["tare"] = t.to_dict()
    c.log(f"tare: bias ({t.bias[0]:.2f}, {t.bias[1]:.2f}, {t.bias[2]:.2f}) N, noise "
          f"{t.force_noise_n:.3f} N"
          + ("" if c.frozen.armed else " (noiseless sensor: frozen-sensor check off)"))
    return t


def calibrate_gravity(m: Episode, tilt_deg: float, azimuths_deg: tuple[float, ...] = (0, 90, 180, 270)
                      ) -> GravityModel:
    """Free-air poses (vertical and tilted at ``azimuths_deg``): identify offsets and weight."""
    c = m.cycle
    c.begin(Phase.CALIBRATE)
    rots, wrenches = [], []
    # first up by what the tilt lowers the peg's rim, plus 2 mm: the poses are in free air
    p = c.cmd.moved(z_mm=c.cmd.z_mm + m.peg.radius_mm * math.sin(math.radians(tilt_deg)) + 2.0)
    c.run(move_to(m, p, guarded=False))
    for tilt, az in [(0.0, 0.0), *((tilt_deg, a) for a in azimuths_deg)]:
        c.run(move_to(m, p.moved(tilt_deg=tilt, azimuth_deg=az), guarded=False))
        w = []
        for _ in range(max(8, round(m.cfg.tare_time_s / c.period_s))):
            c.hold_free()
            w.append(c.robot.read_wrench(filtered=True).as_array())
        rots.append(rot_from_tool(tilt, az))
        wrenches.append(np.mean(w, axis=0))
    g = GravityModel.fit(np.array(rots), np.array(wrenches))
    c.gravity = g
    c.res.calibration["gravity"] = g.to_dict()
    c.log(f"gravity: mass {g.mass_kg:.3f} kg, centre of mass ({g.com_mm[0]:.1f}, {g.com_mm[1]:.1f}, "
          f"{g.com_mm[2]:.1f}) mm, fit rms {g.rms_n:.3f} N"
          + ("" if g.identifiable else " (weight and offsets not separable at these poses)"))
    return g
