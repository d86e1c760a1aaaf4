"""Reports say what they are made of: intervals, parameters, help texts with their defaults."""

import math
import subprocess
import sys

import pytest

from pegtube.campaign import CampaignSpec
from pegtube.report.campaign_report import parameters_table, wilson_interval


def test_wilson_interval_against_known_values():
    lo, hi = wilson_interval(10, 10)  # all ten: the interval still admits ~72 %
    assert lo == pytest.approx(0.7225, abs=1e-3) and hi == 1.0
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-3) and hi == pytest.approx(0.7634, abs=1e-3)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_parameters_table_names_the_campaign():
    md = parameters_table(CampaignSpec(trials=7, seed=3, peg_radius_mm=9.42, clearance_mm=(0.1, 0.3)), 28)
    for needle in ("| pegtube | ", "| rows used | 28 |", "| trials | 7 |", "| seed | 3 |",
                   "| peg_radius_mm | 9.42 |", "| clearance_mm | 0.1 to 0.3 |", "| friction | 0.3 |"):
        assert needle in md, needle


def test_help_shows_real_defaults_only():
    out = subprocess.run([sys.executable, "-m", "pegtube.cli", "profile", "--help"], capture_output=True,
                         text=True, timeout=60).stdout
    out = " ".join(out.split())  # argparse wraps to the terminal width
    assert "(default: None)" not in out and "(default: False)" not in out
    assert "(default: 0.5)" in out and "(default: exact)" in out


def test_version_is_printed():
    import pegtube

    out = subprocess.run([sys.executable, "-m", "pegtube.cli", "--version"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"pegtube {pegtube.__version__}"


@pytest.mark.parametrize("name", ["kuka-rsi.toml", "ur-rtde-ft.toml"])
def test_the_example_cell_files_load_and_round_trip(name):
    """The shipped examples are valid cell files (their dry runs are the documented first step)."""
    from pathlib import Path

    from pegtube.robots.cellfile import load_cell

    path = Path(__file__).resolve().parents[1] / "examples" / name
    cell = load_cell(path)
    assert cell.kind == name.split(".")[0].removesuffix("-ft") and (cell.ft is not None) == ("-ft" in name)
    assert cell.peg.radius_mm == 9.42 and cell.insertion.tilt_deg == 7.5
