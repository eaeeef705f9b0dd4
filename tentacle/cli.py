"""The ``tentacle`` command line: one sub-command per module in ``tentacle.commands``.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a callable taking the parsed arguments and returning an exit code. Heavy
imports live inside those callables so ``tentacle ik`` does not pay for OMPL.

Exit codes (``core.cli``): 0 success; 1 bad input (a bad argument, file or value: one line
on stderr, argparse's usage errors included); 2 the request was valid but not achieved (not
solved, stopped by a fault); 3 an internal error (a bug: the traceback is shown); 130
interrupted.
"""

from __future__ import annotations

import importlib
import sys

from core.cli import ArgumentParser, run_command

# Sub-command modules, in the order `tentacle --help` lists them.
COMMANDS = ["ik", "urdf", "plan", "tour", "execute", "calibrate", "servo", "scene", "carve", "view", "render", "track", "bench"]


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog="tentacle",
        description="Motion planning toolkit for the handheld 6-DoF tendon-driven arm.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"tentacle.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (1, see core.cli.ArgumentParser)
        return int(exc.code or 0)
    return run_command(f"tentacle {args.command}", args.func, args, verbose=args.verbose)


if __name__ == "__main__":
    sys.exit(main())
