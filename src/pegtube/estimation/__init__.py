"""Hole localization from a measured depth profile."""

from pegtube.estimation.estimate import HoleEstimate, angle_diff_deg
from pegtube.estimation.locate import METHODS, locate, locate_arc
from pegtube.estimation.profile_data import (
    CleanProfile,
    ProfileNoise,
    SyntheticProfile,
    clean_profile,
    synthetic_profile,
)

__all__ = [
    "METHODS",
    "CleanProfile",
    "HoleEstimate",
    "ProfileNoise",
    "SyntheticProfile",
    "angle_diff_deg",
    "clean_profile",
    "locate",
    "locate_arc",
    "synthetic_profile",
]
