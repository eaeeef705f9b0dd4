"""A command whose last step fails leaves no new file (issue 16: outputs are written via a
temporary file and a rename, and a command's outputs are committed together)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tentacle.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "examples" / "scenes" / "shelf-01.yaml")


def _fail(*args, **kwargs):
    raise OSError(28, "No space left on device")


@pytest.mark.parametrize("argv, target", [
    (["plan", SCENE, "--target", "cell01-back", "--seed", "1", "--out", "p.json", "--png", "p.png"],
     "tentacle.pictures.render_plan"),
    (["scene", "generate", "shelf", "--seed", "1", "-o", "s.yaml", "--png", "s.png"], "tentacle.env.render_scene"),
    (["track", SCENE, "--target", "cell01-back", "--duration", "0.5", "--out", "t.csv", "--png", "t.png"],
     "tentacle.commands.track._plot"),
])
def test_a_failing_picture_leaves_no_file(argv, target, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(target, _fail)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_the_same_commands_write_both_files(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "generate", "shelf", "--seed", "1", "-o", "s.yaml", "--png", "s.png"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.png", "s.yaml"]
