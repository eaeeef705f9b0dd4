"""The ``tentacle`` command line: one sub-command per module in ``tentacle.commands``.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a callable taking the parsed arguments and returning an exit code. Heavy
imports live inside those callables so ``tentacle ik`` does not pay for OMPL.
Exit codes: 0 success, 1 bad input, 2 the request was valid but not achieved.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from ik.errors import TentacleError

# Sub-command modules, in the order `tentacle --help` lists them.
COMMANDS = ["ik", "urdf", "plan", "tour", "execute", "calibrate", "servo", "scene", "carve", "view", "render", "track", "bench"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except (ValueError, TentacleError, OSError) as exc:
        print(f"tentacle {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"tentacle {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
