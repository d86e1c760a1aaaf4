"""How the blind spiral's pitch sets its success and time: the sensitivity its advocates would ask for.

The spiral (``SpiralStrategy``) covers the plane with an Archimedean path of pitch
``pitch_factor`` x the radial clearance; the peg drops in when its centre passes within the
clearance of the hole's axis, so a pitch above 2 x clearance leaves gaps. Its speed is
2 x clearance / 6 control cycles, capped by the safety layer's contact speed (3.46 mm/s here).
Same seeded starts for every pitch: the paper's Fig. 5 tube and imperfections, friction 0.3,
starts uniform in distance from 0 to 0.5 r (the spiral's own range: beyond it the depth search
wins by far, see the README).

Writes a campaign per pitch in ``docs/cycle_time/spiral_pitch/`` and ``spiral_pitch.png``.

Run: .venv/bin/python benchmarks/spiral_pitch.py [--trials 24] [--workers 2] [--summarize]
"""

from __future__ import annotations

import sys

import _sweep

PITCH = (0.75, 1.0, 1.5, 2.0, 3.0)

if __name__ == "__main__":
    sys.exit(_sweep.main(__doc__ or "", "spiral_pitch",
                         [_sweep.Setting(p, strategy="spiral", options={"pitch_factor": p}) for p in PITCH],
                         24, 0.5 * 9.42, "pitch/c", "",
                         "blind spiral: pitch (x clearance) against time ({trials} starts, 0 to 0.5 r)"))
