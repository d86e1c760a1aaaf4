"""The peg and the tube: validated, frozen descriptions in millimetres."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pegtube.errors import PegtubeError, check_finite_positive, check_number

#: the steepest chamfer a peg may have, from its cap face [deg]
MAX_PEG_CHAMFER_DEG = 60.0


@dataclass(frozen=True)
class Peg:
    """A solid cylindrical peg, long, with or without a chamfer on its bottom edge.

    Args:
        radius_mm: peg radius r in [mm], finite and > 0.
        chamfer_mm: radial width c of a chamfer on the bottom edge in [mm] (0: a sharp edge).
            The cap is then a disc of radius r - c, and a cone rises from its rim to the side,
            which it meets c tan(``chamfer_angle_deg``) up the axis.
        chamfer_angle_deg: the chamfer's angle from the cap face, 0 < angle <= 60 [deg]
            (45: the usual 45 deg chamfer).

    Raises:
        PegtubeError: on a non-finite or non-positive radius, or a chamfer as wide as the peg.
    """

    radius_mm: float
    chamfer_mm: float = 0.0
    chamfer_angle_deg: float = 45.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius_mm", check_finite_positive("radius_mm", self.radius_mm))
        object.__setattr__(self, "chamfer_mm", check_number(
            "peg chamfer_mm", self.chamfer_mm, lo=0.0, hi=self.radius_mm, hi_open=True))
        object.__setattr__(self, "chamfer_angle_deg", check_number(
            "peg chamfer_angle_deg", self.chamfer_angle_deg, lo=0.0, lo_open=True, hi=MAX_PEG_CHAMFER_DEG))

    @property
    def cap_radius_mm(self) -> float:
        """The bottom cap's radius [mm]: r minus the chamfer's width."""
        return self.radius_mm - self.chamfer_mm

    @property
    def chamfer_height_mm(self) -> float:
        """How far up the axis the chamfer meets the side [mm] (c tan(angle))."""
        return self.chamfer_mm * math.tan(math.radians(self.chamfer_angle_deg))

    def lowest_point_mm(self, tilt_rad: float) -> tuple[float, float]:
        """Where the peg's lowest point is at a tilt, relative to the cap centre [mm]:
        (how far out along the lean, how far below). On a flat face the cap centre rests that far
        above it: r sin(tilt) for a sharp edge. With a chamfer it is on the cap's rim while the
        tilt is below the chamfer's angle, else on the chamfer's top circle."""
        st, ct = math.sin(tilt_rad), math.cos(tilt_rad)
        if self.chamfer_mm == 0.0 or tilt_rad <= math.radians(self.chamfer_angle_deg):
            rc = self.cap_radius_mm
            return rc * ct, rc * st
        up = self.chamfer_height_mm
        return self.radius_mm * ct + up * st, self.radius_mm * st - up * ct

    def describe(self) -> str:
        """``"r=9.42 mm"`` or ``"r=9.42 mm, chamfer 0.5 mm x 45 deg"``: for titles and messages."""
        ch = (f", chamfer {self.chamfer_mm:g} mm x {self.chamfer_angle_deg:g} deg"
              if self.chamfer_mm > 0 else "")
        return f"r={self.radius_mm:g} mm{ch}"


@dataclass(frozen=True)
class Tube:
    """A tube standing on a table, or a hole in a plate: solid from the inner radius out, top at z = 0.

    Args:
        inner_radius_mm: hole radius R1 in [mm].
        outer_radius_mm: outer radius R2 in [mm], > R1; ``None`` (or ``math.inf``) for a hole in
            a plate, which has no outer rim (stored as ``None``).
        height_mm: tube height H in [mm] (a plate's thickness); the table is the plane z = -H.
        chamfer_mm: radial width w of a chamfer on the inner edge in [mm] (0: a sharp edge). The
            face then starts at R1 + w and a cone runs down to the bore, which it meets at
            depth w tan(``chamfer_angle_deg``).
        chamfer_angle_deg: the chamfer's angle from the face, 0 < angle <= 45 [deg] (45: the
            usual 45 deg chamfer).

    Raises:
        PegtubeError: on a non-finite or non-positive value, R1 >= R2, or a chamfer that does
            not fit the wall or the height.
    """

    inner_radius_mm: float
    outer_radius_mm: float | None
    height_mm: float = 40.0
    chamfer_mm: float = 0.0
    chamfer_angle_deg: float = 45.0

    def __post_init__(self) -> None:
        for name in ("inner_radius_mm", "height_mm"):
            object.__setattr__(self, name, check_finite_positive(name, getattr(self, name)))
        r2 = self.outer_radius_mm
        if r2 is not None and not (isinstance(r2, int | float) and math.isinf(r2) and r2 > 0):
            object.__setattr__(self, "outer_radius_mm", check_finite_positive("outer_radius_mm", r2))
        else:
            object.__setattr__(self, "outer_radius_mm", None)
        if self.outer_radius_mm is not None and self.inner_radius_mm >= self.outer_radius_mm:
            raise PegtubeError(
                f"inner_radius_mm={self.inner_radius_mm:g} must be smaller than "
                f"outer_radius_mm={self.outer_radius_mm:g}"
            )
        object.__setattr__(self, "chamfer_mm", check_number("chamfer_mm", self.chamfer_mm, lo=0.0))
        object.__setattr__(self, "chamfer_angle_deg", check_number(
            "chamfer_angle_deg", self.chamfer_angle_deg, lo=0.0, lo_open=True, hi=45.0))
        if self.chamfer_mm > 0:
            if self.inner_radius_mm + self.chamfer_mm >= self.outer_bound_mm:
                raise PegtubeError(f"chamfer_mm={self.chamfer_mm:g} does not fit the wall: R1 + chamfer "
                                   f"must stay below outer_radius_mm={self.outer_bound_mm:g}")
            if self.chamfer_depth_mm >= self.height_mm:
                raise PegtubeError(f"chamfer_mm={self.chamfer_mm:g} at {self.chamfer_angle_deg:g} deg is "
                                   f"{self.chamfer_depth_mm:g} mm deep; allowed: less than height_mm="
                                   f"{self.height_mm:g}")

    @property
    def chamfer_depth_mm(self) -> float:
        """How far below the face the chamfer meets the bore [mm] (w tan(angle))."""
        return self.chamfer_mm * math.tan(math.radians(self.chamfer_angle_deg))

    @property
    def face_inner_radius_mm(self) -> float:
        """Where the flat face starts [mm]: R1 + the chamfer width."""
        return self.inner_radius_mm + self.chamfer_mm

    @classmethod
    def plate(cls, inner_radius_mm: float, thickness_mm: float = 40.0) -> Tube:
        """A hole of radius R1 in a plate (no outer rim)."""
        return cls(inner_radius_mm, None, thickness_mm)

    @property
    def is_plate(self) -> bool:
        """True for a hole in a plate (no outer rim)."""
        return self.outer_radius_mm is None

    @property
    def outer_bound_mm(self) -> float:
        """R2 in [mm] for the kernels: ``math.inf`` for a plate."""
        return math.inf if self.outer_radius_mm is None else self.outer_radius_mm

    @property
    def wall_mm(self) -> float:
        """Wall thickness R2 - R1 in [mm] (``math.inf`` for a plate)."""
        return self.outer_bound_mm - self.inner_radius_mm

    @property
    def mean_radius_mm(self) -> float:
        """Mean radius (R1 + R2) / 2 in [mm] (``math.inf`` for a plate)."""
        return 0.5 * (self.inner_radius_mm + self.outer_bound_mm)

    def describe(self) -> str:
        """``"R1=9.7 R2=12.65 mm"`` or ``"R1=9.7 mm in a plate"``: for titles and messages."""
        ch = (f", chamfer {self.chamfer_mm:g} mm x {self.chamfer_angle_deg:g} deg"
              if self.chamfer_mm > 0 else "")
        if self.outer_radius_mm is None:
            return f"R1={self.inner_radius_mm:g} mm in a plate{ch}"
        return f"R1={self.inner_radius_mm:g} R2={self.outer_radius_mm:g} mm{ch}"


def check_fit(peg: Peg, tube: Tube) -> None:
    """Raise :class:`PegtubeError` unless the peg is narrower than the hole (r < R1)."""
    if peg.radius_mm >= tube.inner_radius_mm:
        raise PegtubeError(
            f"peg radius_mm={peg.radius_mm:g} must be smaller than the tube's "
            f"inner_radius_mm={tube.inner_radius_mm:g} (the peg must fit the hole)"
        )


#: the part sizes a cell (the controller, the simulated cell, their tests) is validated for [mm]:
#: the exact geometry is checked against the brute-force reference over r 2-50 mm, radial
#: clearance 0.01-3 mm and walls 0.5-15 mm (a thicker wall is nearer a plate, also checked), and
#: the NIST 4 mm peg (r 1.994 mm) runs in the benchmark. The geometry itself takes any size.
CELL_RANGES_MM = {"peg radius r": (1.5, 50.0), "radial clearance R1 - r": (0.01, 3.0),
                  "wall R2 - R1": (0.5, 50.0), "tube height": (1.0, 500.0)}


def check_cell_parts(peg: Peg, tube: Tube) -> None:
    """Raise :class:`PegtubeError` unless the parts lie in the range a cell is validated for
    (:data:`CELL_RANGES_MM`): a 100 m peg is a unit mistake, not a part."""
    def within(name: str, v: float) -> None:
        lo, hi = CELL_RANGES_MM[name]
        if not lo <= v <= hi:
            raise PegtubeError(f"{name} = {v:g} mm is outside what the cell is validated for: "
                               f"{lo:g} to {hi:g} mm (lengths are in millimetres)")

    within("peg radius r", peg.radius_mm)
    check_fit(peg, tube)
    within("radial clearance R1 - r", tube.inner_radius_mm - peg.radius_mm)
    if tube.outer_radius_mm is not None:
        within("wall R2 - R1", tube.outer_radius_mm - tube.inner_radius_mm)
    within("tube height", tube.height_mm)


MAX_TILT_DEG = 45.0


def check_tilt(tilt_deg: float) -> float:
    """Return the tilt as float if it lies in [0, 45) degrees, else raise PegtubeError."""
    try:
        t = float(tilt_deg)
    except (TypeError, ValueError):
        raise PegtubeError(f"tilt_deg={tilt_deg!r} is not a number; allowed: 0 <= tilt < 45") from None
    if not (0.0 <= t < MAX_TILT_DEG):
        raise PegtubeError(f"tilt_deg={tilt_deg!r} is out of range; allowed: 0 <= tilt < 45 degrees")
    return t
