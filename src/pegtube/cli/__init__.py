"""The ``pegtube`` command line. Millimetres, degrees and newtons, like the paper.

Every bad input ends with one line on stderr naming the value and what is allowed, exit code 2.
One module per command group, each pairing its parsers with its handlers.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from pegtube.cli import campaign, geometry, locate, reproduce, robot, simulate
from pegtube.cli._common import EXIT_USAGE, Parser
from pegtube.errors import PegtubeError

_GROUPS = (geometry, locate, simulate, campaign, robot, reproduce)


def build_parser() -> Parser:
    """The full ``pegtube`` parser with all subcommands."""
    from pegtube import __version__

    parser = Parser(prog="pegtube", description=__doc__.splitlines()[0].replace("``", ""))
    parser.add_argument("--version", action="version", version=f"pegtube {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for group in _GROUPS:
        group.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pegtube`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PegtubeError as exc:
        sys.stderr.write(f"pegtube: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("pegtube: interrupted; results written so far are kept\n")
        return 130
    except BrokenPipeError:
        # the reader of our output went away (``pegtube ... --json | head``): not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # a full disk, a read-only folder, ...: one line, nothing half-written
        sys.stderr.write(f"pegtube: error: {exc.strerror or exc}"
                         + (f": {exc.filename}" if getattr(exc, "filename", None) else "") + "\n")
        return EXIT_USAGE


__all__ = ["build_parser", "main"]
