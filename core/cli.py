"""The convention every command-line entry point follows (``tentacle``, ``python -m
benchmarks.batch``): logging set up once, bad input in one line on stderr, and the exit codes
0 success, 1 bad input, 2 valid but not achieved (the command's own return), 130 interrupted.
"""

from __future__ import annotations

import logging
import sys
from typing import Callable

from core.errors import TentacleError


def run_command(prog: str, func: Callable, args, verbose: bool = False) -> int:
    """Call ``func(args)`` and turn what it raises into the exit code and one line.

    Parameters
    ----------
    prog : the name the error line starts with ("tentacle bench", ...)
    func : the command; returns an exit code (None counts as 0)
    args : its parsed arguments
    verbose : log at INFO level instead of WARNING
    """
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(func(args) or 0)
    except (ValueError, TentacleError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
