"""The ``nozzlepath`` command line: one subcommand per verb, each in its own module."""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import sys

from .._version import __version__
from .common import interrupted, run_guarded

# Each verb module defines ``add_parser(subparsers)`` returning its parser and ``run(args) -> int``.
VERBS = ("zmap", "ito", "check", "plan", "slice", "simulate", "batch", "warmup")


def _summary(name: str) -> str:
    """A verb's one-line help, read from its module's source (the ``help=`` of its add_parser call), not imported."""
    full = f"{__name__}.{name}"
    tree = ast.parse(importlib.util.find_spec(full).loader.get_source(full))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_parser":
            for kw in node.keywords:
                if kw.arg == "help" and isinstance(kw.value, ast.Constant):
                    return kw.value.value
    return (ast.get_docstring(tree) or name).splitlines()[0]


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser for ``argv``: only the verb it names is imported (none for ``--help``, ``--version`` or a typo).

    Verb modules import the heavy machinery (numba kernels) inside ``run``, so help and argument errors stay
    fast. ``argv=None`` builds every verb.
    """
    named = next((a for a in argv if not a.startswith("-")), None) if argv is not None else None
    parser = argparse.ArgumentParser(
        prog="nozzlepath",
        description="Collision-free non-planar toolpaths for point-based 3-D printers, from a Z-map.",
    )
    parser.add_argument("--version", action="version", version=f"nozzlepath {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name in VERBS:
        if argv is None or name == named:
            module = importlib.import_module(f"{__name__}.{name}")
            verb_parser = module.add_parser(sub)
            verb_parser.set_defaults(_run=module.run)
        else:
            sub.add_parser(name, help=_summary(name), add_help=False)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(argv).parse_args(argv)
    except KeyboardInterrupt:  # during the verb's imports
        return interrupted()
    return run_guarded(args._run, args)


if __name__ == "__main__":
    sys.exit(main())
