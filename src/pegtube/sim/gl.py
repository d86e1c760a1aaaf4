"""MuJoCo with an OpenGL backend that can load, chosen before ``mujoco`` is first imported.

MuJoCo picks its GL backend from ``MUJOCO_GL`` at import, and a backend whose library is missing
breaks the import itself (``MUJOCO_GL=osmesa`` without libOSMesa raises inside PyOpenGL), taking
the physics down with the rendering. The physics never needs GL, so pegtube decides first:

* ``MUJOCO_GL`` set to a backend whose library is found: used as it is.
* unset on Linux without a display: ``egl`` (offscreen), else ``osmesa``, if their library is
  found; with a display MuJoCo's own default (GLFW).
* the requested or chosen backend's library missing: the next one that is found, with one warning
  line; if none is, rendering is disabled (``MUJOCO_GL=disable``): simulations run, videos are
  skipped with a warning, everything else is written.

Every ``import mujoco`` in pegtube goes through :func:`mujoco_module`.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from types import ModuleType

_LIBS = {"egl": ("EGL",), "osmesa": ("OSMesa",), "glfw": ("glfw", "glfw3"), "glx": ("GL",)}
_OFF = ("disable", "disabled", "off", "false", "0")

#: why rendering is off (set when pegtube had to disable it), else None
rendering_off_reason: str | None = None


def _found(backend: str) -> bool:
    return any(ctypes.util.find_library(n) for n in _LIBS.get(backend, ()))


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_backend(environ: dict[str, str] | os._Environ[str] | None = None,
                   found: dict[str, bool] | None = None, display: bool | None = None,
                   platform: str | None = None) -> tuple[str | None, str | None]:
    """(the MUJOCO_GL value to use or None to leave it, a warning or None). Pure: for the tests."""
    env = os.environ if environ is None else environ
    have = found if found is not None else {b: _found(b) for b in _LIBS}
    disp = _has_display() if display is None else display
    plat = sys.platform if platform is None else platform
    want = env.get("MUJOCO_GL", "").strip().lower()
    if not plat.startswith("linux") or want in _OFF:
        return None, None
    if want:
        windowed = want in ("glx", "glfw")  # these open a window: they need a display
        if want not in _LIBS or (have.get(want) and (disp or not windowed)):
            return None, None  # loads (or is not a backend name: MuJoCo's own error says so)
        fallbacks = [b for b in ("egl", "osmesa") if b != want]
        if windowed and have.get(want):  # installed, but no display: GLFW would only warn twice
            for b in fallbacks:
                if have.get(b):
                    return b, f"pegtube: MUJOCO_GL={want} needs a display (DISPLAY is not set); using {b}"
            return "disable", (f"pegtube: MUJOCO_GL={want} needs a display (DISPLAY is not set) and "
                               "neither libEGL nor libOSMesa is installed: rendering is off (no videos); "
                               "the physics is unaffected")
    elif disp:
        return None, None  # MuJoCo's default, GLFW on the display
    else:
        fallbacks = ["egl", "osmesa"]
    for b in fallbacks:
        if have.get(b):
            return b, (f"pegtube: MUJOCO_GL={want} cannot load (its library is not installed); using {b}"
                       if want else None)
    why = f"MUJOCO_GL={want} cannot load" if want else "no display"
    return "disable", (f"pegtube: {why} and neither libEGL nor libOSMesa is installed: rendering is off "
                       "(no videos); the physics is unaffected")


def mujoco_module() -> ModuleType:
    """``import mujoco``, after choosing a GL backend that loads (see the module doc)."""
    global rendering_off_reason
    if "mujoco" not in sys.modules:
        value, warning = choose_backend()
        if value is not None:
            os.environ["MUJOCO_GL"] = value
            if value == "disable":
                rendering_off_reason = warning
        if warning:
            sys.stderr.write(warning + "\n")
    import mujoco

    return mujoco
