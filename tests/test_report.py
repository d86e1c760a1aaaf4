"""Reports say what they are made of: intervals, parameters, help texts with their defaults."""

import math

import numpy as np
import pytest

from cli import pegtube_cli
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
    out = pegtube_cli("profile", "--help").stdout
    out = " ".join(out.split())  # argparse wraps to the terminal width
    assert "(default: None)" not in out and "(default: False)" not in out
    assert "(default: 0.5)" in out and "(default: exact)" in out
    top = pegtube_cli("--help").stdout
    assert "``" not in top and "Millimetres, degrees and newtons" in top  # no RST markup
    for cmd in ("locate", "simulate", "campaign", "insert"):  # one default per option, never two
        text = pegtube_cli(cmd, "--help").stdout
        flat = " ".join(text.split())
        for chunk in flat.split(" --")[1:]:
            assert chunk.count("(default") <= 1, (cmd, chunk)


def test_version_is_printed():
    import pegtube

    out = pegtube_cli("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"pegtube {pegtube.__version__}"


@pytest.mark.parametrize("name", ["kuka-rsi.toml", "ur-rtde-ft.toml", "ros2.toml"])
def test_the_example_cell_files_load_and_round_trip(name):
    """The shipped examples are valid cell files (their dry runs are the documented first step)."""
    from pathlib import Path

    from pegtube.robots.cellfile import load_cell

    path = Path(__file__).resolve().parents[1] / "examples" / name
    cell = load_cell(path)
    assert cell.kind == name.split(".")[0].removesuffix("-ft") and (cell.ft is not None) == ("-ft" in name)
    assert cell.peg.radius_mm == 9.42 and cell.insertion.tilt_deg == 7.5


def test_a_band_with_no_trials_breaks_the_line_and_says_so_and_edges_are_not_rounded_away():
    """A band with no trials is '-' in the table and a gap in the figure (a line was drawn across
    it); a strategy with no success shows '-' for its times, not 'nan s'; band edges are printed as
    they are (1.15, not 1.1 beside an axis tick at 1.148)."""
    from pegtube.report.campaign_report import figures, markdown

    def row(strategy, frac, ok):
        return {"strategy": strategy, "offset_frac": frac, "offset_mm": 9.0 * frac, "success": ok,
                "robot_time_s": 13.0, "peak_force_n": 10.0, "peak_true_force_n": 12.0,
                "false_success": False, "outcome": "inserted" if ok else "timeout", "fault_kind": "",
                "peg_radius_mm": 9.0, "inner_radius_mm": 9.28, "outer_radius_mm": 12.28, "tilt_deg": 7.5}

    rows = [row("depth", 0.1, True), row("depth", 1.148, True), row("spiral", 0.1, False),
            row("spiral", 1.148, False)]
    md = markdown(rows)
    assert "0.8-1 r" in md and "1.2-1.15 r" not in md and "1-1.15 r" in md
    spiral = next(line for line in md.splitlines() if line.startswith("| spiral | 2 |"))
    assert "nan" not in spiral and "| - |" in spiral
    ax = figures(rows)["success_vs_offset"].axes[0]
    depth_line = ax.get_lines()[0]
    ys = np.asarray(depth_line.get_ydata(), dtype=float)
    assert np.isnan(ys).sum() >= 2  # the empty bands between 0.4 and 1.0 r are gaps, not a line
    assert [t.get_text() for t in ax.get_xticklabels()][-1] == "1.15"
