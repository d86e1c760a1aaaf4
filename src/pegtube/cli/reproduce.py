"""``pegtube reproduce``: the paper's figures and numbers, side by side."""

from __future__ import annotations

import argparse
from typing import Any

from pegtube.cli._common import int_between, require_mujoco

#: how many pegs the peg experiment may have (``--pegs``)
peg_count = int_between(1, 1000, "pegs")


def register(sub: Any) -> None:
    rr = sub.add_parser("reproduce", help="the paper's figures and numbers, side by side")
    rr.add_argument("--out", default="reproduce-output", metavar="DIR", help="output folder")
    rr.add_argument("--quick", action="store_true", help="10 pegs instead of 40 in the peg experiment")
    rr.add_argument("--pegs", type=peg_count, metavar="N",
                    help="pegs in the peg experiment (default: 40, the paper's; 10 with --quick)")
    rr.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args: argparse.Namespace) -> int:
    require_mujoco()
    from pegtube.report.reproduce import reproduce

    reproduce(args.out, quick=args.quick, pegs=args.pegs)
    return 0
