"""The convention every command-line entry point follows (``tentacle``, ``python -m
benchmarks.batch``): logging set up once, bad input in one line on stderr, and the exit codes

    0 success; 1 bad input (a TentacleError or an OSError, and argparse's usage errors);
    2 valid but not achieved (the command's own return); 3 an internal error (a bug: the
    traceback is shown, labelled as one); 130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from typing import Callable

from tentacle.core.errors import TentacleError

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_ACHIEVED, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

#: Modules of the optional extras (pyproject.toml) -> the extra that installs them.
EXTRAS = {"viser": "viewer", "dask": "bench", "distributed": "bench"}


class ArgumentParser(argparse.ArgumentParser):
    """argparse with usage errors in one line and exit code 1 (2 means "valid, not achieved").

    Sub-parsers made with ``add_subparsers`` are of this class too.
    """

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _missing_extra(exc: BaseException) -> str | None:
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        return EXTRAS.get(exc.name.split(".")[0])
    return None


def run_command(prog: str, func: Callable, args, verbose: bool = False) -> int:
    """Call ``func(args)`` and turn what it raises into the exit code and one line.

    Parameters
    ----------
    prog : the name the error line starts with ("tentacle bench", ...)
    func : the command; returns an exit code (None counts as 0)
    args : its parsed arguments
    verbose : log at INFO level instead of WARNING

    Bad input raises a ``TentacleError`` (or an ``OSError`` for a file or device the user
    named): one line, exit 1, as is a missing optional extra (the line names the pip install).
    Anything else is a bug of the toolkit: its traceback is printed with a line saying so, exit 3.
    """
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(func(args) or 0)
    except (TentacleError, OSError) as exc:
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001: anything else is ours to fix
        extra = _missing_extra(exc)
        if extra is not None:  # an optional extra of this command is not installed
            print(f"{prog}: error: this needs {exc.name}, which is not installed: "
                  f"pip install 'tentacle[{extra}]'", file=sys.stderr)
            return EXIT_BAD_INPUT
        traceback.print_exc()
        print(f"{prog}: internal error: this is a bug in tentacle, please report it with the "
              "traceback above", file=sys.stderr)
        return EXIT_BUG
