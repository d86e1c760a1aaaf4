"""What the straight peg sliding on the face judges every cycle: the face under it, and the drop
of the force over the hole (shared by the advance and the spiral)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pegtube.control.episode import DROP_CONFIRM_S
from pegtube.control.outcome import Abort, FaultKind
from pegtube.control.reading import Reading
from pegtube.control.state import HoleFound

if TYPE_CHECKING:
    from pegtube.control.episode import Episode

#: the drop also needs the peg to sink this far below its height on the face (2x the 5 N sag)
DROP_SINK_MM = 0.05

__all__ = ["DROP_CONFIRM_S", "DROP_SINK_MM", "drop_count", "dropped", "note_surface"]


def drop_count(m: Episode, r: Reading, below: int, z_on: float) -> tuple[int, float]:
    """Cycles in a row with the force low, and the height of the last cycle on the face."""
    low = m.cfg.drop_force_frac * m.cfg.contact_force_n
    if r.fz_low < low:
        return below + 1, z_on
    # on the face only if both readings agree (the guard may be holding a value through a jump)
    return 0, r.pose.z_mm if min(r.fz, r.fz_guarded) >= low else z_on


def dropped(m: Episode, r: Reading, below: int, z_on: float, z_face: float) -> bool:
    """The force drop over the hole: low for :data:`DROP_CONFIRM_S` *and* the peg sinking.

    A peg that bounces off the face (a contact transient) or steps down off a burr loses the force
    too, but it does not sink: it comes back to the face. Over the hole it sinks below both the
    face at the start and its last height on the face. Sinking the drop depth below the face
    counts on its own.

    A chamfered hole lets the straight peg slide down its cone, losing force and sinking, up to
    the chamfer's depth before the peg is over the bore: nothing above that depth (and a margin)
    counts.
    """
    surf = m.state.surface_z_mm
    on_cone = surf is not None and r.pose.z_mm > surf - m.tube.chamfer_depth_mm - DROP_SINK_MM
    if m.tube.chamfer_mm > 0 and on_cone:
        return False
    if r.pose.z_mm < z_face - m.cfg.drop_depth_mm:
        return True
    return below >= m.drop_cycles and r.pose.z_mm < min(z_on, z_face) - DROP_SINK_MM


def note_surface(m: Episode, z_face: float) -> bool:
    """The straight peg resting on the face under F_desired: the measured surface height.

    It must agree with the surface in use; otherwise the peg rests on something else. Returns
    True when the peg is already below the face with no force: it is over the hole.

    Raises:
        Abort: (bad contact) when the peg rests more than the tolerance off the surface.
    """
    cfg, c = m.cfg, m.cycle
    sag = cfg.contact_force_n / cfg.tool_stiffness_n_per_mm if cfg.tool_stiffness_n_per_mm else 0.0
    z = z_face + sag
    surf = m.surface()
    if z < surf - cfg.surface_tolerance_mm:
        # straightening left the peg below the face: it is in the bore's mouth, perhaps leaning on
        # its edge (or beside the tube, or on something lower): nothing to advance to; the
        # force-limited insertion and the proof decide
        c.log(f"the straight peg is already {surf - z:.3f} mm below the face: over the hole")
        m.evidence.hole_found = HoleFound("below the face after straightening", (c.last.x_mm, c.last.y_mm))
        return True
    if abs(z - surf) > cfg.surface_tolerance_mm:
        raise Abort(f"the straight peg rests at z = {z:.3f} mm, {z - surf:+.3f} mm from the surface "
                    f"(allowed +- {cfg.surface_tolerance_mm:g} mm): it is not on the tube's face",
                    FaultKind.BAD_CONTACT)
    if m.state.measured_surface_z_mm is None:
        m.state.measured_surface_z_mm = z
        m.evidence.surface_measured_z_mm = z
    return False
