"""Holding still under the force loop on a contact (the settle, and the locate while it computes:
:meth:`pegtube.control.cycle.Cycle.hold_while`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pegtube.control.phase import Phase

if TYPE_CHECKING:
    from pegtube.control.cycle import Motion
    from pegtube.control.episode import Episode


#: holding on the first contact, before the rotation (the depth means nothing before it settles)
SETTLE = Phase.SETTLE
#: holding while the profile is localized
LOCATE = Phase.LOCATE


def hold_force(m: Episode, duration_s: float, phase: Phase | None = None) -> Motion[None]:
    """PI admittance on z at the current pose for ``duration_s`` (the contact force held)."""
    c = m.cycle
    if phase is not None:
        c.begin(phase)
    adm = m.admittance(m.cfg.contact_force_n, 5.0)
    p = c.cmd
    z = p.z_mm
    r = None
    for _ in range(max(1, round(duration_s / c.period_s))):
        if r is not None:
            z += adm.dz_mm(r.fz_guarded, c.period_s, r.fz)
        r = yield p.moved(z_mm=z)
