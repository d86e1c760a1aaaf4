"""pegtube: blind hole localization for robotic peg-in-tube assembly.

Implements and extends Udai, Joshi & Saha, "Depth-based Localization for Robotic Peg-in-Tube
Assembly": exact contact geometry, hole localization from a depth profile, the search-and-insert
controller, and a MuJoCo robot cell. Millimetres, degrees and newtons throughout the public API.
"""

from pegtube.errors import PegtubeError
from pegtube.estimation import (
    HoleEstimate,
    ProfileNoise,
    locate,
    synthetic_profile,
)
from pegtube.geometry import (
    ContactState,
    DepthProfile,
    Peg,
    SafeOffset,
    Tube,
    depth_at,
    depth_profile,
    hole_direction_deg,
    safe_offset,
)

__version__ = "0.1.0"

__all__ = [
    "ContactState",
    "DepthProfile",
    "HoleEstimate",
    "Peg",
    "PegtubeError",
    "ProfileNoise",
    "SafeOffset",
    "Tube",
    "__version__",
    "depth_at",
    "depth_profile",
    "hole_direction_deg",
    "locate",
    "safe_offset",
    "synthetic_profile",
]
