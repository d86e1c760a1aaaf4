"""Bad input to the Python API raises PegtubeError naming the value and what is allowed."""

import numpy as np
import pytest

import pegtube as pt


@pytest.mark.parametrize("kwargs,match", [
    ({"radius_mm": -1.0}, "radius_mm=-1.0"),
    ({"radius_mm": float("nan")}, "radius_mm=nan"),
    ({"radius_mm": "abc"}, "not a number"),
])
def test_bad_peg(kwargs, match):
    with pytest.raises(pt.PegtubeError, match=match):
        pt.Peg(**kwargs)


def test_bad_tube():
    with pytest.raises(pt.PegtubeError, match="must be smaller than outer_radius_mm"):
        pt.Tube(12.0, 10.0)
    with pytest.raises(pt.PegtubeError, match="height_mm=inf"):
        pt.Tube(9.7, 12.65, float("inf"))
    for bad, match in ((float("nan"), "outer_radius_mm=nan"), (float("-inf"), "outer_radius_mm=-inf"),
                       ("wide", "not a number"), (-3.0, "outer_radius_mm=-3.0")):
        with pytest.raises(pt.PegtubeError, match=match):
            pt.Tube(9.7, bad)
    assert pt.Tube(9.7, None).is_plate and pt.Tube(9.7, float("inf")).outer_radius_mm is None


def test_bad_profile_inputs():
    peg, tube = pt.Peg(9.42), pt.Tube(9.70, 12.65)
    with pytest.raises(pt.PegtubeError, match="must fit the hole"):
        pt.depth_profile(pt.Peg(9.70), tube, 7.5, (0, 0))
    for tilt in (-1.0, 45.0, float("nan")):
        with pytest.raises(pt.PegtubeError, match="0 <= tilt < 45"):
            pt.depth_profile(peg, tube, tilt, (0, 0))
    with pytest.raises(pt.PegtubeError, match="last axis of length 2"):
        pt.depth_profile(peg, tube, 7.5, (1.0, 2.0, 3.0))
    with pytest.raises(pt.PegtubeError, match="non-finite"):
        pt.depth_profile(peg, tube, 7.5, (np.nan, 0.0))
    with pytest.raises(pt.PegtubeError, match="allowed: exact, paper"):
        pt.depth_profile(peg, tube, 7.5, (0, 0), model="fancy")  # type: ignore[arg-type]
    with pytest.raises(pt.PegtubeError, match="step_deg"):
        pt.depth_profile(peg, tube, 7.5, (0, 0), step_deg=0.0)
    assert issubclass(pt.PegtubeError, ValueError)
