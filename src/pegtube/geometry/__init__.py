"""Contact geometry of a tilted peg on a tube: exact model, the paper's model, safe offset."""

from pegtube.geometry.parts import Peg, Tube
from pegtube.geometry.profile import (
    MODELS,
    ContactState,
    DepthProfile,
    depth_at,
    depth_profile,
    hole_direction_deg,
)
from pegtube.geometry.safe_offset import SafeOffset, safe_offset

__all__ = [
    "MODELS",
    "ContactState",
    "DepthProfile",
    "Peg",
    "SafeOffset",
    "Tube",
    "depth_at",
    "depth_profile",
    "hole_direction_deg",
    "safe_offset",
]
