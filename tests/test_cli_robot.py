"""``pegtube insert``, ``check`` and ``robot-files`` from the command line, with a cell file."""

import json
import os
import textwrap

import pytest

from cli import pegtube_cli

# one worker runs every test that keeps a wall clock, one after another (make test: --dist
# loadgroup): here the dry runs (a paced peer, an F/T box on its own clock); the rest run anywhere
wall_clock = pytest.mark.xdist_group("realtime")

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


def cli(*args, fresh=False, env=None):
    """In this process (what ends before a link connects: a bad flag, a bad cell file, the robot
    files, a printed configuration), or ``fresh`` (or with ``env``) where a link connects and keeps
    time."""
    return pegtube_cli(*args, fresh=fresh, timeout=300, env=env)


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


def test_insert_with_a_cell_file_dry_run_and_check(tmp_path):  # lock-step: on any worker
    """The first dry run after an install (an empty numba cache): the simulated controller waits
    0.5 s for each answer, and the descent's first kernel once compiled for seconds inside the
    loop; everything is loaded before the link connects."""
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0"))
    proc = cli("insert", "--config", str(f), "--dry-run", "--json",
               env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty-numba-cache")})
    assert proc.returncode == 0, proc.stderr + proc.stdout[-600:]
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["evidence"]["proven"] and rec["extra"]["dry_run_truly_inserted"]
    proc = cli("check", "--config", str(f), "--dry-run", "--jog", "--seconds", "1", fresh=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "check passed" in proc.stdout and "jog: the robot followed" in proc.stdout
    assert "force budget" in proc.stdout
    # the lock-step peer's clock waits: long work runs in place, no worker process is started
    assert "long work runs in place" in proc.stdout and "off-loop worker" not in proc.stdout


def test_check_link_errors_are_one_line():
    f = cli("check", "--robot", "ur-rtde", "--host", "127.0.0.1", "--port", "1", *PARTS, "--surface-z", "0",
            fresh=True)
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


@wall_clock
@pytest.mark.slow
def test_insert_and_check_with_an_external_ft_sensor_dry_run(tmp_path):
    """With ``[ft]`` the force comes only from the (emulated) Net F/T box, read back through pynetft
    (the fast preset: the box streams on the wall clock, and its shorter episode proves the same)."""
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface='surface_z_mm = 0.0\npreset = "fast"')
                 + '\n[ft]\nkind = "ati"\nhost = "127.0.0.1"\nrate_hz = 1000.0\n')
    proc = cli("insert", "--config", str(f), "--dry-run", "--json", fresh=True)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["success"] and rec["evidence"]["proven"] and rec["extra"]["dry_run_truly_inserted"]
    proc = cli("check", "--robot", "ur-rtde", "--host", "127.0.0.1", *PARTS, "--surface-z", "0",
               "--dry-run", "--ft", "onrobot", "--ft-host", "127.0.0.1", "--ft-counts-per-force", "1000",
               "--ft-counts-per-torque", "100000", "--seconds", "1", fresh=True)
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


# --- the flags are a view of the cell file -----------------------------------------------------
FLAGS_AND_FILES = {
    "kuka-rsi": (
        ["--robot", "kuka-rsi", "--host", "192.168.1.10", "--port", "49153",
         "--controller-host", "192.168.1.147", "--mode", "relative", "--sentype", "MYCELL",
         "--vertical", "0", "90", "0", "--timeout", "0.4",
         *PARTS, "--surface-z", "412.3", "--strategy", "spiral",
         "--ft", "ati", "--ft-host", "192.168.1.1", "--ft-rate", "500", "--ft-counts-per-force", "1000000",
         "--ft-counts-per-torque", "1000"],
        """[robot]
        kind = "kuka-rsi"
        bind_host = "192.168.1.10"
        bind_port = 49153
        controller_host = "192.168.1.147"
        mode = "relative"
        sentype = "MYCELL"
        vertical_abc_deg = [0, 90, 0]
        timeout_s = 0.4
        [parts]
        peg_radius_mm = 9.42
        inner_radius_mm = 9.70
        outer_radius_mm = 12.65
        [search]
        tilt_deg = 7.5
        surface_z_mm = 412.3
        strategy = "spiral"
        [ft]
        kind = "ati"
        host = "192.168.1.1"
        rate_hz = 500
        counts_per_force = 1000000
        counts_per_torque = 1000
        """),
    "ur-rtde": (
        ["--robot", "ur-rtde", "--host", "192.168.0.10", "--frequency", "500",
         "--vertical", "3.14159", "0", "0", "--peg-radius", "4.0", "--inner-radius", "4.1", "--plate",
         "--tube-height", "23", "--chamfer", "0.3", "--peg-chamfer", "0.4", "--peg-chamfer-angle", "30",
         "--chamfer-angle", "30", "--tilt", "5", "--touch-off", "--method", "fit"],
        """[robot]
        kind = "ur-rtde"
        host = "192.168.0.10"
        frequency_hz = 500.0
        vertical_rotvec = [3.14159, 0, 0]
        [parts]
        peg_radius_mm = 4.0
        inner_radius_mm = 4.1
        plate = true
        tube_height_mm = 23.0
        chamfer_mm = 0.3
        chamfer_angle_deg = 30.0
        peg_chamfer_mm = 0.4
        peg_chamfer_angle_deg = 30.0
        [search]
        tilt_deg = 5.0
        touch_off = true
        method = "fit"
        """),
    "ros2": (
        ["--robot", "ros2", "--frequency", "100", "--vertical", "0", "1", "0", "0", "--timeout", "2", *PARTS,
         "--surface-z", "0"],
        """[robot]
        kind = "ros2"
        rate_hz = 100.0
        vertical_quat_xyzw = [0.0, 1.0, 0.0, 0.0]
        timeout_s = 2.0
        [parts]
        peg_radius_mm = 9.42
        inner_radius_mm = 9.70
        outer_radius_mm = 12.65
        [search]
        tilt_deg = 7.5
        surface_z_mm = 0.0
        """),
}


def flags_cell(*argv):
    from pegtube.cli import build_parser
    from pegtube.cli.robot import cell_from_args

    return cell_from_args(build_parser().parse_args(["insert", *argv]))


@pytest.mark.parametrize("kind", list(FLAGS_AND_FILES))
def test_flags_and_the_equivalent_cell_file_are_the_same_cell(kind, tmp_path):
    from pegtube.robots.cellfile import load_cell

    flags, text = FLAGS_AND_FILES[kind]
    f = tmp_path / "cell.toml"
    f.write_text(textwrap.dedent("        " + text))
    from_file, from_flags = load_cell(f), flags_cell(*flags)
    assert from_flags == from_file
    # and with only the required flags, every other setting is the cell file's default
    minimal = {"kuka-rsi": ["--host", "192.168.1.10"], "ur-rtde": ["--host", "192.168.0.10"],
               "ros2": []}[kind]
    key = {"kuka-rsi": 'bind_host = "192.168.1.10"\n', "ur-rtde": 'host = "192.168.0.10"\n', "ros2": ""}[kind]
    f.write_text(f'[robot]\nkind = "{kind}"\n{key}[parts]\npeg_radius_mm = 9.42\ninner_radius_mm = 9.70\n'
                 "outer_radius_mm = 12.65\n[search]\ntilt_deg = 7.5\nsurface_z_mm = 0.0\n")
    assert flags_cell("--robot", kind, *minimal, *PARTS, "--surface-z", "0") == load_cell(f)


def test_the_defaults_that_used_to_differ_between_the_flags_and_a_cell_file():
    rsi = flags_cell("--robot", "kuka-rsi", "--host", "10.0.0.2", *PARTS, "--surface-z", "0").robot
    assert (rsi.sentype, rsi.vertical_abc_deg, rsi.timeout_s) == ("PEGTUBE", (0.0, 180.0, 0.0), 0.5)
    from pegtube.cli.robot import KINDS
    from pegtube.robots.cellfile import ROBOT_KINDS

    assert KINDS == ROBOT_KINDS  # --robot offers every kind a cell file accepts


@pytest.mark.parametrize("kind", list(FLAGS_AND_FILES))
def test_print_config_is_a_cell_file_that_loads_back_to_the_same_cell(kind, tmp_path, capsys):
    from pegtube.cli import main
    from pegtube.robots.cellfile import load_cell

    flags = FLAGS_AND_FILES[kind][0]
    assert main(["insert", *flags, "--print-config"]) == 0
    out, err = capsys.readouterr()
    f = tmp_path / "printed.toml"
    f.write_text(out)
    assert err == "" and load_cell(f) == flags_cell(*flags)


def test_print_config_from_the_command_line_and_with_a_cell_file(tmp_path):
    proc = cli("insert", "--robot", "ros2", *PARTS, "--touch-off", "--print-config")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith('[robot]\nkind = "ros2"\n') and "touch_off = true" in proc.stdout
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0"))
    proc = cli("check", "--config", str(f), "--print-config")
    assert proc.returncode == 0 and 'sentype = "PEGTUBE"' in proc.stdout and "[search.safety]" in proc.stdout


@pytest.mark.parametrize("argv,needle", [
    (["--robot", "ur-rtde", "--host", "h", "--sentype", "X"], "--sentype is not a setting of --robot ur-rtde "
                                                                "(only of kuka-rsi)"),
    (["--robot", "ros2", "--port", "5"], "--port is not a setting of --robot ros2"),
    (["--robot", "ros2", "--ft-host", "1.2.3.4"], "--ft-host needs --ft ati, netft or onrobot"),
    (["--robot", "ros2", "--vertical", "1", "0", "0"], "vertical_quat_xyzw=(1.0, 0.0, 0.0): four numbers"),
    (["--robot", "kuka-rsi", "--host", "h", "--vertical", "0", "0"], "vertical_abc_deg=(0.0, 0.0): three"),
    (["--config", "cell.toml", "--mode", "relative"], "--config replaces the link, part and procedure flags; "
                                                      "remove --mode"),
])
def test_a_flag_that_is_not_a_key_of_this_cell_is_one_line(argv, needle):
    parts = [] if "--config" in argv else [*PARTS, "--surface-z", "0"]
    one_line_error(cli("check", *argv, *parts, "--print-config"), needle)


def test_an_old_flat_limit_key_in_a_cell_file_is_one_line(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0").replace('mode = "absolute"',
                                                                   'mode = "absolute"\nmax_step_mm = 0.3'))
    one_line_error(cli("check", "--config", str(f), "--dry-run"),
                   "[robot]: max_step_mm has moved: set max_step_mm in [robot.limits]")


def test_robot_files_are_written_with_the_link_configs_defaults(tmp_path):
    """The robot side agrees with the link's defaults: the SENTYPE, the port and the cycle a
    KUKA adapter uses unless told otherwise, servoj's time at the RTDE link's rate."""
    from pegtube.robots import RsiConfig, RtdeConfig
    from pegtube.robots.robot_files import servo_time_for

    rsi, rtde = RsiConfig(), RtdeConfig()
    proc = cli("robot-files", "--robot", "kuka-rsi", "--out", str(tmp_path / "a"), "--pc-ip", "10.1.1.5")
    assert proc.returncode == 0, proc.stderr
    xml = (tmp_path / "a" / "pegtube_rsi_ethernet.xml").read_text()
    assert f"<SENTYPE>{rsi.sentype}</SENTYPE>" in xml and f"<PORT>{rsi.bind_port}</PORT>" in xml
    assert "RSI_ON(#ABSOLUTE, #IPO)" in (tmp_path / "a" / "pegtube_rsi.src").read_text()
    assert rsi.mode == "absolute" and rsi.period_s == 0.012
    proc = cli("robot-files", "--robot", "ur-rtde", "--out", str(tmp_path / "u"))
    script = (tmp_path / "u" / "pegtube_servo.script").read_text()
    assert proc.returncode == 0 and f"t={servo_time_for(rtde.frequency_hz):g}" in script
    # a cell file gives the same files as the flags that amount to it
    f = tmp_path / "cell.toml"
    f.write_text(CELL.format(surface="surface_z_mm = 0.0").replace('mode = "absolute"', 'mode = "relative"'))
    assert cli("robot-files", "--config", str(f), "--out", str(tmp_path / "c")).returncode == 0
    assert cli("robot-files", "--robot", "kuka-rsi", "--pc-ip", "127.0.0.1", "--mode", "relative", "--out",
               str(tmp_path / "f")).returncode == 0
    for name in ("pegtube_rsi_ethernet.xml", "pegtube_rsi.src"):
        assert (tmp_path / "c" / name).read_text() == (tmp_path / "f" / name).read_text()
    one_line_error(cli("robot-files", "--robot", "kuka-rsi", "--out", str(tmp_path)), "needs --pc-ip")
    one_line_error(cli("robot-files", "--robot", "ur-rtde", "--mode", "relative", "--out", str(tmp_path)),
                   "--mode is not a setting of --robot ur-rtde")
