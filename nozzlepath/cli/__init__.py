"""The ``nozzlepath`` command line: one subcommand per verb, each in its own module."""

from __future__ import annotations

import argparse
import importlib
import sys

from .common import run_guarded

# Each verb module defines ``add_parser(subparsers)`` returning its parser and ``run(args) -> int``.
VERBS = ("zmap", "ito", "check", "plan", "slice", "simulate")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="nozzlepath",
        description="Collision-free non-planar toolpaths for point-based 3-D printers, from a Z-map.",
    )
    parser.add_argument("--version", action="version", version=f"nozzlepath {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name in VERBS:
        module = importlib.import_module(f"{__name__}.{name}")
        verb_parser = module.add_parser(sub)
        verb_parser.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return run_guarded(args._run, args)


if __name__ == "__main__":
    sys.exit(main())
