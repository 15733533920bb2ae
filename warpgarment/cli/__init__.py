"""The ``warpgarment`` command line: one small builder per subcommand (:mod:`.scene`,
:mod:`.data`, :mod:`.fitting`), the shared flags from parent parsers (:mod:`.common`). Errors
in the input end in one line and exit status 2."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from . import data, fitting, scene
from .common import Parser, parents


def build_parser() -> Parser:
    """The ``warpgarment`` parser with every subcommand."""
    p = Parser(prog="warpgarment", description="Recover a 3D garment from one image, ready "
                                                     "to simulate.")
    sub = p.add_subparsers(dest="command", required=True)
    shared = parents()
    for add in scene.COMMANDS + data.COMMANDS + fitting.COMMANDS:
        add(sub, shared)
    return p


def main(argv=None) -> int:
    os.environ.setdefault("WARPGARMENT_KERNEL_CACHE",
                          str(Path.home() / ".cache" / "warpgarment" / "warp"))
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"warpgarment: error: {exc}", file=sys.stderr)
        return 2
