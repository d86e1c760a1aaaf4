"""The GL backend: chosen before MuJoCo loads; no working backend means no video, never no result."""

import json
import subprocess
import sys

from pegtube.sim.gl import choose_backend

ALL = {"egl": True, "osmesa": True, "glfw": True, "glx": True}
NONE = dict.fromkeys(ALL, False)
LINUX = {"platform": "linux"}


def test_choice_of_backend():
    # asked for and loadable: left alone
    assert choose_backend({"MUJOCO_GL": "osmesa"}, ALL, False, **LINUX) == (None, None)
    # unset without a display: offscreen egl, silently; with a display: MuJoCo's default
    assert choose_backend({}, ALL, False, **LINUX) == ("egl", None)
    assert choose_backend({}, ALL, True, **LINUX) == (None, None)
    # asked for but its library is missing: the next that loads, with one warning
    value, warn = choose_backend({"MUJOCO_GL": "osmesa"}, {**ALL, "osmesa": False}, False, **LINUX)
    assert value == "egl" and "MUJOCO_GL=osmesa cannot load" in warn
    # nothing loads: rendering off, the physics unaffected
    value, warn = choose_backend({"MUJOCO_GL": "egl"}, NONE, False, **LINUX)
    assert value == "disable" and "rendering is off" in warn and "physics is unaffected" in warn
    assert choose_backend({}, NONE, False, **LINUX)[0] == "disable"
    # off on purpose, another OS, or a value MuJoCo itself will reject: not pegtube's call
    assert choose_backend({"MUJOCO_GL": "disable"}, NONE, False, **LINUX) == (None, None)
    assert choose_backend({}, NONE, False, platform="darwin") == (None, None)
    assert choose_backend({"MUJOCO_GL": "vulkan"}, ALL, False, **LINUX) == (None, None)
    # a windowed backend without a display: one line of pegtube's, not GLFW's two raw warnings
    value, warn = choose_backend({"MUJOCO_GL": "glx"}, ALL, False, **LINUX)
    assert value == "egl" and warn == "pegtube: MUJOCO_GL=glx needs a display (DISPLAY is not set); using egl"
    assert choose_backend({"MUJOCO_GL": "glfw"}, ALL, True, **LINUX) == (None, None)  # with one: as asked
    value, warn = choose_backend({"MUJOCO_GL": "glx"}, {**NONE, "glx": True}, False, **LINUX)
    assert value == "disable" and "needs a display" in warn


def run_simulate(tmp_path, env_gl):
    """A fresh process (the backend is chosen before MuJoCo loads); the fast preset's shorter
    episode, as the backend is all these tests are about."""
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    if env_gl is not None:
        env["MUJOCO_GL"] = env_gl
    out = {k: tmp_path / f"{env_gl}.{k}" for k in ("mp4", "png", "json")}
    proc = subprocess.run([sys.executable, "-m", "pegtube.cli", "simulate", "--peg-radius", "9.42",
                           "--inner-radius", "9.70", "--outer-radius", "12.65", "--tilt", "7.5", "--offset",
                           "-5", "-3", "--preset", "fast", "--video", str(out["mp4"]), "--video-fps", "4",
                           "--plot", str(out["png"]), "--save", str(out["json"]), "--json"],
                          capture_output=True, text=True, timeout=300, env=env)
    return proc, out


def test_an_unloadable_backend_falls_back_and_still_renders(tmp_path):
    import ctypes.util

    if ctypes.util.find_library("OSMesa") or not ctypes.util.find_library("EGL"):
        import pytest

        pytest.skip("needs a machine with libEGL and without libOSMesa (as the CI host)")
    proc, out = run_simulate(tmp_path, "osmesa")
    assert proc.returncode == 0, proc.stderr
    assert out["mp4"].stat().st_size > 10_000 and out["png"].exists() and out["json"].exists()
    assert "Traceback" not in proc.stderr
    assert "MUJOCO_GL=osmesa cannot load" in proc.stderr and "using egl" in proc.stderr


def test_no_rendering_skips_the_video_and_writes_everything_else(tmp_path):
    proc, out = run_simulate(tmp_path, "disable")
    assert proc.returncode == 0, proc.stderr
    assert not out["mp4"].exists() and out["png"].exists() and out["json"].exists()
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    warn = [line for line in lines if not line.startswith("written ")]
    assert len(warn) == 1 and warn[0].startswith("pegtube: no video: cannot render offscreen"), proc.stderr
    # what it wrote, one line each, on stderr (stdout is the JSON); the video it could not make is not named
    assert sorted(set(lines) - set(warn)) == sorted([f"written {out['json']}", f"written {out['png']}"])
    rec = json.loads(proc.stdout)
    assert rec["success"] and "no video" in rec["extra"]["video_skipped"]
    from importlib.metadata import version

    env = json.loads(out["json"].read_text())["environment"]  # what the saved episode was made with
    assert env["mujoco"] == version("mujoco") and env["numpy"] == version("numpy") and env["cpu"]
