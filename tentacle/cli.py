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
import re
import sys

from tentacle.core.cli import ArgumentParser, run_command

# Sub-command modules, in the order `tentacle --help` lists them.
COMMANDS = ["ik", "urdf", "plan", "tour", "inspect", "execute", "calibrate", "servo", "scene", "carve", "view", "render", "track", "bench", "warmup"]


def build_parser(only: str | None = None) -> ArgumentParser:
    """The command line's parser; with ``only``, just that sub-command's (the parser a
    run needs: registering every command imports their modules, and some of those pull in
    numba or the benchmarks at start-up)."""
    parser = ArgumentParser(
        prog="tentacle",
        description="Motion planning toolkit for the handheld 6-DoF tendon-driven arm.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS if only is None else [only]:
        importlib.import_module(f"tentacle.commands.{name}").register(sub)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The sub-command ``argv`` names, when it names a known one after the global options
    (``-v``); None otherwise (then every command is registered, for help and errors)."""
    for tok in argv:
        if tok in ("-v", "--verbose"):
            continue
        return tok if tok in COMMANDS else None
    return None


# A comma-separated list of numbers ("-2.05,0,1.2"): argparse would take a leading minus
# sign for an option, so such a value is glued to the option before it ("--sim-start=...").
_NUMBER_LIST = re.compile(r"^-[0-9.]+(e[-+]?[0-9]+)?(,[-+]?[0-9.]+(e[-+]?[0-9]+)?)+$", re.I)


def _glue_negative_lists(argv: list[str]) -> list[str]:
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBER_LIST.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = _glue_negative_lists(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser(_command_of(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (1, see core.cli.ArgumentParser)
        return int(exc.code or 0)
    return run_command(f"tentacle {args.command}", args.func, args, verbose=args.verbose)


if __name__ == "__main__":
    sys.exit(main())
