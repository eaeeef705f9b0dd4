"""A taken viewer port (issue 22 item 8): viser moves on to the next free one, which was silent.
An explicit ``--port`` / ``track --view`` that is taken is refused; the default moving on is said."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tentacle.cli import main
from tentacle.commands import view
from tentacle.commands.args import CommandInputError

ROOT = Path(__file__).resolve().parents[3]
SCENE = str(ROOT / "examples" / "scenes" / "shelf-01.yaml")


@pytest.fixture
def taken():
    """A port some other server listens on."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", 0))
    s.listen()
    yield s.getsockname()[1]
    s.close()


def test_port_taken_probe(taken):
    assert view.port_taken("127.0.0.1", taken)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    assert not view.port_taken("127.0.0.1", free)
    assert not view.port_taken("no-such-host.invalid", free)  # the server says what is wrong


@pytest.mark.parametrize("argv, option", [
    (["view", SCENE, "--port", "{port}"], "--port"),
    (["track", SCENE, "--target", "cell01-back", "--duration", "0.1", "--view", "{port}"], "--view"),
])
def test_an_explicit_taken_port_is_refused(taken, argv, option, capsys):
    rc = main([a.replace("{port}", str(taken)) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 1
    assert out == ""  # no viewer was started (viser prints its banner on stdout)
    assert err.strip().splitlines() == [
        f"tentacle {argv[0]}: error: {option}: port {taken} on 127.0.0.1 is taken; choose another port"]


def test_the_default_port_moving_on_is_said(taken, monkeypatch, capsys):
    from tentacle import content as content_mod
    from tentacle.viewer import Viewer

    monkeypatch.setattr(view, "DEFAULT_PORT", taken)
    v = Viewer(content_mod.load(SCENE), port=taken)  # what `view` does without --port
    try:
        served = v.server.get_port()
        assert served != taken
        capsys.readouterr()
        view.check_port(served, "127.0.0.1", None, v.close)
        assert capsys.readouterr().err == (
            f"port {taken} on 127.0.0.1 is taken: serving on {served} instead\n")
        # the same move after an explicit port (taken between the probe and the start) is refused
        closed = []
        with pytest.raises(CommandInputError, match=f"--port: port {taken} on 127.0.0.1 is taken"):
            view.check_port(served, "127.0.0.1", taken, lambda: closed.append(True))
        assert closed == [True]
    finally:
        v.close()
