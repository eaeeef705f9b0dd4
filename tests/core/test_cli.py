"""core.cli: exit codes and one error line."""

from __future__ import annotations

import pytest

from tentacle.core.cli import ArgumentParser, run_command
from tentacle.core.errors import TentacleError


@pytest.mark.parametrize("exc, code", [(TentacleError("bad\nfile"), 1), (OSError("no disk"), 1),
                                       (KeyboardInterrupt(), 130)])
def test_errors_become_one_line_and_a_code(exc, code, capsys):
    def func(args):
        raise exc

    assert run_command("prog", func, None) == code
    err = capsys.readouterr().err
    assert err.startswith("prog: ") and len(err.strip().splitlines()) == 1


def test_return_codes_pass_through():
    assert run_command("prog", lambda a: None, None) == 0
    assert run_command("prog", lambda a: 2, None) == 2


@pytest.mark.parametrize("exc", [ZeroDivisionError(), ValueError("not a TentacleError")])
def test_other_errors_are_bugs_shown_with_their_traceback(exc, capsys):
    def func(args):
        raise exc

    assert run_command("prog", func, None) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and type(exc).__name__ in err and "this is a bug" in err


def test_usage_errors_are_one_line_and_exit_1(capsys):
    p = ArgumentParser(prog="prog")
    p.add_argument("--n", type=int)
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--n", "x"])
    assert exc.value.code == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("module, extra", [("viser", "viewer"), ("distributed", "bench"), ("dask.array", "bench")])
def test_a_missing_extra_names_its_install_in_one_line(module, extra, capsys):
    def command(args):
        raise ModuleNotFoundError(f"No module named '{module}'", name=module)

    assert run_command("tentacle x", command, None) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"tentacle x: error: this needs {module}, which is not installed: "
                                        f"pip install 'tentacle[{extra}]'"]


def test_a_missing_required_module_is_a_bug(capsys):
    def command(args):
        raise ModuleNotFoundError("No module named 'numba'", name="numba")

    assert run_command("tentacle x", command, None) == 3
    assert "internal error" in capsys.readouterr().err
