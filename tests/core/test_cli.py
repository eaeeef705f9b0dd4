"""core.cli: exit codes and one error line."""

from __future__ import annotations

import pytest

from core.cli import run_command
from core.errors import TentacleError


@pytest.mark.parametrize("exc, code", [(ValueError("bad value"), 1), (TentacleError("bad file"), 1),
                                       (OSError("no disk"), 1), (KeyboardInterrupt(), 130)])
def test_errors_become_one_line_and_a_code(exc, code, capsys):
    def func(args):
        raise exc

    assert run_command("prog", func, None) == code
    err = capsys.readouterr().err
    assert err.startswith("prog: ") and len(err.strip().splitlines()) == 1


def test_return_codes_pass_through():
    assert run_command("prog", lambda a: None, None) == 0
    assert run_command("prog", lambda a: 2, None) == 2


def test_other_errors_are_not_swallowed():
    def func(args):
        raise ZeroDivisionError

    with pytest.raises(ZeroDivisionError):
        run_command("prog", func, None)
