"""What every command shares: the parser class, argument types, the parts flags, progress."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from pegtube.errors import PegtubeError

EXIT_USAGE = 2


class _DefaultsFormatter(argparse.HelpFormatter):
    """Shows an option's default where it has one (not for required ones, flags, or None).

    An option whose default lives elsewhere (a cell file's key: the default is its config
    dataclass's) carries ``default_text``, a function giving it, called only when help is shown.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default_text = getattr(action, "default_text", None)
        if default_text is not None:
            return f"{text} (default: {default_text()})"
        d = action.default
        if ("%(default)" in text or action.required or d is None or d is False or d is argparse.SUPPRESS
                or isinstance(action, argparse._HelpAction)):
            return text
        return text + " (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, exit code 2, no usage dump; defaults in the help."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        kw.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kw)

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"pegtube: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def finite(text: str) -> float:
    """An argparse type: a finite float."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def positive(text: str) -> float:
    """An argparse type: a finite float > 0."""
    v = finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return v


def nonneg_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


def int_between(lo: int, hi: int, noun: str) -> Callable[[str], int]:
    """An argparse type: an integer from ``lo`` to ``hi``; ``noun`` names its unit in the error."""
    def parse(text: str) -> int:
        v = nonneg_int(text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} {noun} is not allowed ({lo} to {hi})")
        return v
    return parse


#: a video's frame rate (``--video-fps``)
video_fps = int_between(1, 60, "frames per second")


def port(text: str) -> int:
    """An argparse type: a TCP/UDP port."""
    v = nonneg_int(text)
    if not 0 < v < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port (1 to 65535)")
    return v


def add_parts(p: argparse.ArgumentParser, tilt: bool = True, required: bool = True,
              defaults: bool = True) -> None:
    """The peg-and-tube flags every geometric command takes (``defaults=False``: the optional ones
    default to None, absent: the cell file's flags, whose defaults are the cell file's)."""
    g = p.add_argument_group("peg and tube [mm]")
    g.add_argument("--peg-radius", type=finite, required=required, metavar="MM", help="peg radius r")
    g.add_argument("--peg-chamfer", type=finite, default=0.0 if defaults else None, metavar="MM",
                   help="radial width of a chamfer on the peg's bottom edge (0: a sharp edge)")
    g.add_argument("--peg-chamfer-angle", type=finite, default=45.0 if defaults else None, metavar="DEG",
                   help="the peg chamfer's angle from the cap face, 0 < angle <= 60")
    g.add_argument("--inner-radius", type=finite, required=required, metavar="MM",
                   help="tube inner radius R1")
    outer = g.add_mutually_exclusive_group(required=required)
    outer.add_argument("--outer-radius", type=finite, metavar="MM", help="tube outer radius R2")
    outer.add_argument("--plate", action="store_true",
                       help="a hole in a plate (no outer rim) in place of a tube; "
                            "--tube-height is its thickness")
    g.add_argument("--tube-height", type=finite, default=40.0 if defaults else None, metavar="MM",
                   help="tube height H")
    g.add_argument("--chamfer", type=finite, default=0.0 if defaults else None, metavar="MM",
                   help="radial width of a chamfer on the inner edge (0: a sharp edge)")
    g.add_argument("--chamfer-angle", type=finite, default=45.0 if defaults else None, metavar="DEG",
                   help="the chamfer's angle from the face, 0 < angle <= 45")
    if tilt:
        g.add_argument("--tilt", type=finite, required=required, metavar="DEG",
                       help="peg tilt from vertical, 0 <= tilt < 45")


#: below these a value is more likely radians or metres than degrees or millimetres
_SMALL_TILT_DEG, _SMALL_RADIUS_MM = 0.5, 0.5


def unit_hints(args: argparse.Namespace) -> list[str]:
    """Warnings for values that look like the wrong unit: a tilt that is a plausible angle in
    radians, a radius that is a plausible length in metres. They run (a tiny part is allowed)."""
    out = []
    tilt = getattr(args, "tilt", None)
    if tilt is not None and 0.0 < tilt < _SMALL_TILT_DEG:
        out.append(f"--tilt {tilt:g}: tilts are in degrees; {tilt:g} rad would be "
                   f"{math.degrees(tilt):.2f} deg (the paper's tilt is 7.5 deg)")
    for flag, name in (("--peg-radius", "peg_radius"), ("--inner-radius", "inner_radius"),
                       ("--outer-radius", "outer_radius")):
        v = getattr(args, name, None)
        if v is not None and 0.0 < v < _SMALL_RADIUS_MM:
            out.append(f"{flag} {v:g}: radii are in millimetres; {v:g} m would be {1e3 * v:g} mm")
    return out


def parts(args: argparse.Namespace) -> tuple[Any, Any]:
    from pegtube.geometry import Peg, Tube

    for hint in unit_hints(args):
        sys.stderr.write(f"pegtube: warning: {hint}\n")
    return Peg(radius_mm=args.peg_radius, chamfer_mm=args.peg_chamfer,
               chamfer_angle_deg=args.peg_chamfer_angle), Tube(
        inner_radius_mm=args.inner_radius, outer_radius_mm=None if args.plate else args.outer_radius,
        height_mm=args.tube_height, chamfer_mm=args.chamfer, chamfer_angle_deg=args.chamfer_angle)


def output_path(path: str | None, suffixes: tuple[str, ...], what: str) -> Path | None:
    """Validate an output file before any work: known suffix, an existing folder, not a folder."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise PegtubeError(f"{what} {path!r}: the file name must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise PegtubeError(f"{what} {path!r} is a directory; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise PegtubeError(f"{what} {path!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise PegtubeError(f"{what} {path!r}: the folder {str(parent)!r} is not writable")
    return p


def say_written(args: argparse.Namespace, *paths: Path | None) -> None:
    """One line per file a command wrote ("written PATH"), on stderr when stdout is JSON."""
    out = sys.stderr if getattr(args, "json", False) else sys.stdout
    for p in paths:
        if p is not None and p.exists():
            print(f"written {p}", file=out)


def progress_printer(label: str) -> Callable[[float], None]:
    """A one-line progress indicator on stderr (only on a terminal)."""
    if not sys.stderr.isatty():
        return lambda t: None

    def show(t: float) -> None:
        sys.stderr.write(f"\r{label}: robot time {t:5.1f} s")
        sys.stderr.flush()

    return show


def require_mujoco() -> None:
    """Import MuJoCo now, so that a broken GL setting is one line, not a traceback."""
    try:
        from pegtube.sim.gl import mujoco_module

        mujoco_module()
    except (ImportError, RuntimeError, OSError, AttributeError) as exc:
        raise PegtubeError(f"MuJoCo cannot start: {exc} (MUJOCO_GL allows egl, osmesa or glfw)") from None


def add_log_options(p: argparse.ArgumentParser) -> None:
    """``--log FILE.mcap`` and ``--view [PORT]`` (docs/logs.md)."""
    p.add_argument("--log", metavar="FILE.mcap",
                   help="log every control cycle and event in MCAP with ROS 2 message types (Foxglove, "
                        "PlotJuggler, ros2 bag; docs/logs.md)")
    p.add_argument("--view", type=port, nargs="?", const=8765, metavar="PORT",
                   help="serve the same channels live on 127.0.0.1:PORT while it runs (Foxglove's "
                        "WebSocket protocol; PORT 8765 if not given)")


def open_log(args: argparse.Namespace, peg_radius_mm: float, *, lossless: bool) -> Any:
    """The episode log ``--log``/``--view`` ask for (a context manager giving it, or None).

    Opened before anything moves: a bad path or a taken port is a one-line error then.
    """
    import contextlib

    if args.log is None and args.view is None:
        return contextlib.nullcontext(None)
    from pegtube.logs import EpisodeLog, check_log_path

    if args.log is not None:
        check_log_path(args.log)
    log = EpisodeLog(args.log, peg_radius_mm, lossless=lossless, view_port=args.view)
    if log.url is not None:
        out = sys.stderr if getattr(args, "json", False) else sys.stdout
        print(f"live view at {log.url} (Foxglove: Open connection > Foxglove WebSocket; layout "
              "docs/foxglove-layout.json)", file=out, flush=True)
    return _closing_log(log, args)


def _closing_log(log: Any, args: argparse.Namespace) -> Any:
    import contextlib

    @contextlib.contextmanager
    def cm() -> Any:
        try:
            yield log
        finally:
            log.close()
    return cm()


def say_logged(args: argparse.Namespace, log: Any) -> None:
    """"written FILE.mcap (what it holds)", after the other files a command wrote."""
    if log is not None and log.path is not None:
        out = sys.stderr if getattr(args, "json", False) else sys.stdout
        print(f"written {log.path} ({log.summary})", file=out)
