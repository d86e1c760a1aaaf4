"""``pegtube insert``, ``check`` and ``robot-files`` from the command line, with a cell file."""

import json
import subprocess
import sys
import textwrap

import pytest

PARTS = ["--peg-radius", "9.42", "--inner-radius", "9.70", "--outer-radius", "12.65", "--tilt", "7.5"]
CELL = textwrap.dedent("""\
    [robot]
    kind = "kuka-rsi"
    bind_host = "127.0.0.1"
    mode = "absolute"
    sentype = "PEGTUBE"
    vertical_abc_deg = [0.0, 180.0, 0.0]

    [parts]
    peg_radius_mm = 9.42
    inner_radius_mm = 9.70
    outer_radius_mm = 12.65

    [search]
    strategy = "depth"
    tilt_deg = 7.5
    {surface}
    [search.safety]
    force_limit_n = 40.0
    """)


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "pegtube.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def one_line_error(proc, needle, code=2):
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert needle in proc.stderr, proc.stderr


def test_insert_never_runs_with_a_silent_surface_height():
    one_line_error(cli("insert", "--robot", "kuka-rsi", "--host", "127.0.0.1", *PARTS), "--surface-z MM")
    one_line_error(cli("insert", "--robot", "kuka-rsi", "--host", "127.0.0.1", *PARTS, "--surface-z", "0",
                       "--touch-off"), "not both")


@pytest.mark.parametrize("surface,needle", [
    ("", "[search] needs surface_z_mm (the tube top's height"),
    ("surface_z_mm = 0.0\ntouch_off = true", "not both"),
    ("surface_z_mm = '0'", "surface_z_mm='0' is not a number"),
    ("surface_z_mm = 0.0\nforce_limt_n = 3", "unknown keys ['force_limt_n']"),
])
def test_cell_file_errors_name_the_file_table_and_key(tmp_path, surface, needle):
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface=surface))
    proc = cli("insert", "--config", str(f), "--dry-run")
    one_line_error(proc, needle)
    assert str(f) in proc.stderr


def test_insert_with_a_cell_file_dry_run_and_check(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0"))
    proc = cli("insert", "--config", str(f), "--dry-run", "--json")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["evidence"]["proven"] and rec["extra"]["dry_run_truly_inserted"]
    proc = cli("check", "--config", str(f), "--dry-run", "--jog", "--seconds", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "check passed" in proc.stdout and "jog: the robot followed" in proc.stdout
    assert "force budget" in proc.stdout


def test_check_link_errors_are_one_line():
    f = cli("check", "--robot", "ur-rtde", "--host", "127.0.0.1", "--port", "1", *PARTS, "--surface-z", "0")
    one_line_error(f, "robot link failed: cannot reach the RTDE server", code=1)


def test_robot_files(tmp_path):
    proc = cli("robot-files", "--robot", "kuka-rsi", "--out", str(tmp_path), "--mode", "relative",
               "--pc-ip", "10.1.1.5")
    assert proc.returncode == 0, proc.stderr
    assert "RSI_ON(#RELATIVE, #IPO)" in (tmp_path / "pegtube_rsi.src").read_text()
    assert "<IP_NUMBER>10.1.1.5</IP_NUMBER>" in (tmp_path / "pegtube_rsi_ethernet.xml").read_text()
    proc = cli("robot-files", "--robot", "ur-rtde", "--out", str(tmp_path), "--watchdog", "0.2")
    assert proc.returncode == 0 and "while stale < 25:" in (tmp_path / "pegtube_servo.script").read_text()
    # an e-Series at 500 Hz: servoj every 2 ms, the watchdog still 0.2 s (100 calls)
    proc = cli("robot-files", "--robot", "ur-rtde", "--out", str(tmp_path), "--watchdog", "0.2",
               "--frequency", "500")
    script = (tmp_path / "pegtube_servo.script").read_text()
    assert proc.returncode == 0 and "while stale < 100:" in script and "t=0.002" in script
    pc = ["--pc-ip", "10.1.1.5"]
    proc = cli("robot-files", "--robot", "kuka-rsi", "--out", str(tmp_path), "--period", "0.004", *pc)
    assert proc.returncode == 0 and "#IPO_FAST" in (tmp_path / "pegtube_rsi.src").read_text()
    one_line_error(cli("robot-files", "--robot", "kuka-rsi", "--out", str(tmp_path), "--period", "0.01", *pc),
                   "an RSI context runs at 0.012 s")


@pytest.mark.slow
def test_insert_and_check_with_an_external_ft_sensor_dry_run(tmp_path):
    """With ``[ft]`` the force comes only from the (emulated) Net F/T box, read back through pynetft."""
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0")
                 + '\n[ft]\nkind = "ati"\nhost = "127.0.0.1"\nrate_hz = 1000.0\n')
    proc = cli("insert", "--config", str(f), "--dry-run", "--json")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["evidence"]["proven"] and rec["extra"]["dry_run_truly_inserted"]
    proc = cli("check", "--robot", "ur-rtde", "--host", "127.0.0.1", *PARTS, "--surface-z", "0",
               "--dry-run", "--ft", "onrobot", "--ft-host", "127.0.0.1", "--ft-counts-per-force", "1000",
               "--ft-counts-per-torque", "100000", "--seconds", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "check passed" in proc.stdout and "link: ft           onrobot" in proc.stdout


def test_bad_ft_table_is_one_line(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0") + '\n[ft]\nkind = "atl"\n')
    one_line_error(cli("insert", "--config", str(f), "--dry-run"), "kind='atl'")
    one_line_error(cli("check", "--robot", "kuka-rsi", "--host", "127.0.0.1", *PARTS, "--surface-z", "0",
                       "--ft", "netft", "--ft-rate", "-5"), "-5")


@pytest.mark.parametrize("change,needle", [
    (("peg_radius_mm = 9.42", "peg_radius_mm = 100000.0"),
     "peg radius r = 100000 mm is outside what the cell"),
    (("inner_radius_mm = 9.70\nouter_radius_mm = 12.65", "inner_radius_mm = 19.70\nouter_radius_mm = 22.65"),
     "radial clearance R1 - r = 10.28 mm is outside"),
    (("force_limit_n = 40.0", "force_limit_n = 1e6"), "force_limit_n=1000000.0 is out of range; allowed"),
    (("force_limit_n = 40.0", "workspace_radius_mm = 1e6"), "workspace_radius_mm=1000000.0 is out of range"),
])
def test_absurd_parts_and_limits_are_refused_in_one_line(tmp_path, change, needle):
    """A 100 m peg once ran and failed in the approach; a limit of 1e6 N was taken as given."""
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0").replace(*change))
    one_line_error(cli("insert", "--config", str(f), "--dry-run"), needle)
    one_line_error(cli("check", "--config", str(f), "--dry-run"), needle)
