"""The ``tentacle`` command line: one sub-command per module in ``tentacle.commands``.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a callable taking the parsed arguments and returning an exit code. Heavy
imports live inside those callables so ``tentacle ik`` does not pay for OMPL.

Exit codes: 0 success; 1 bad input (a bad argument, file or value: one line on stderr,
argparse's usage errors included); 2 the request was valid but not achieved (not solved,
stopped by a fault); 3 an internal error (a bug: the traceback is shown); 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import traceback

from core.errors import TentacleError

# Sub-command modules, in the order `tentacle --help` lists them.
COMMANDS = ["ik", "urdf", "plan", "execute", "calibrate", "servo", "scene", "carve", "view", "render", "track", "bench"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_ACHIEVED, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class Parser(argparse.ArgumentParser):
    """argparse with usage errors in one line on exit code 1 (2 means "valid request, not achieved")."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="tentacle",
        description="Motion planning toolkit for the handheld 6-DoF tendon-driven arm.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"tentacle.commands.{name}").register(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (1, see Parser.error)
        return int(exc.code or 0)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    name = f"tentacle {args.command}"
    try:
        return int(args.func(args) or 0)
    except TentacleError as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # a file or device the user named: missing, unreadable, busy
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:  # noqa: BLE001: anything else is ours to fix
        traceback.print_exc()
        print(f"{name}: internal error: this is a bug in tentacle, please report it with the "
              "traceback above", file=sys.stderr)
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
