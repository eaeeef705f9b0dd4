"""``--clearance`` on plan, tour and execute: bad values get one line and exit 1, nothing written;
a good one reaches the checker."""

from __future__ import annotations

import argparse

import pytest

from tentacle.cli import main
from tentacle.core.tolerances import DEFAULT_CLEARANCE_M

from tests.tentacle.test_cli_bad_input import PLAN, SCENE, SIM, TARGET

COMMANDS = {
    "plan": ["plan", SCENE, "--target", TARGET],
    "tour": ["tour", SCENE, "--out", "t.json"],
    "execute": ["execute", PLAN, *SIM],
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("bad", ["nan", "-0.001", "0.0501", "inf", "1mm"])
def test_bad_clearance_gets_one_line_and_exit_1(command, bad, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main([*COMMANDS[command], f"--clearance={bad}"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(lines) == 1, lines
    assert "argument --clearance" in lines[0] and "Traceback" not in lines[0]
    assert list(tmp_path.rglob("*")) == []


def test_the_flag_defaults_to_the_planning_default():
    from tentacle.commands import execute, plan, tour

    for mod in (plan, tour, execute):
        ap = argparse.ArgumentParser()
        mod.register(ap.add_subparsers())
        args = ap.parse_args([*COMMANDS[mod.__name__.rsplit(".", 1)[1]]])
        assert args.clearance == DEFAULT_CLEARANCE_M
        args = ap.parse_args([*COMMANDS[mod.__name__.rsplit(".", 1)[1]], "--clearance", "0.003"])
        assert args.clearance == 0.003


def test_plan_and_execute_keep_the_margin(tmp_path, monkeypatch, capsys):
    """A plan made at 2 mm passes execute's re-check at 2 mm and is refused at 20 mm (its
    start keeps less)."""
    import json

    from tentacle import env
    from tentacle.ik import Arm

    monkeypatch.chdir(tmp_path)
    assert main(["plan", SCENE, "--target", TARGET, "--clearance", "0.002", "--seed", "0",
                 "--out", "p.json", "--time", "1"]) == 0
    path = json.loads((tmp_path / "p.json").read_text())["path"]
    scene = env.Scene.load(SCENE)
    assert env.path_clearance(path, env.CollisionChecker(scene, Arm())) >= 0.002 - 1e-12
    capsys.readouterr()
    assert main(["execute", "p.json", *SIM, "--dry-run", "--clearance", "0.002"]) == 0
    assert main(["execute", "p.json", *SIM, "--dry-run", "--clearance", "0.02"]) != 0
    assert "collides" in capsys.readouterr().err


def test_plan_and_tour_record_the_paths_smallest_clearance(tmp_path, monkeypatch, capsys):
    """``min_clearance_m`` in plan.json and tour.json: at least the margin planned with (a
    certified lower bound) and at most the least clearance of densely sampled states."""
    import json

    import numpy as np

    from tentacle import env
    from tentacle.core.motion import densify
    from tentacle.ik import Arm

    monkeypatch.chdir(tmp_path)
    assert main(["plan", SCENE, "--target", TARGET, "--clearance", "0.002", "--seed", "0",
                 "--out", "p.json", "--time", "1"]) == 0
    assert main(["tour", SCENE, "--clearance", "0.002", "--seed", "0", "--out", "t.json",
                 "--time", "1"]) in (0, 2)
    assert "clearance >=" in capsys.readouterr().out
    checker = env.CollisionChecker(env.Scene.load(SCENE), Arm())
    for name in ("p.json", "t.json"):
        data = json.loads((tmp_path / name).read_text())
        Q = np.array(data["path"] if "path" in data
                     else np.concatenate([leg["path"] for leg in data["legs"]]))
        dense = densify(Q, 0.005)
        sampled = min(checker.clearance(q) for q in dense)
        assert 0.002 - 1e-9 <= data["min_clearance_m"] <= sampled + 1e-9, name
