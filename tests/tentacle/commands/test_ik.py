"""``tentacle ik`` and ``tentacle urdf`` from the command line."""

from __future__ import annotations

import json

import numpy as np

from tentacle import ik
from tentacle.cli import main


def test_ik_json_lists_every_solution_and_range(capsys):
    assert main(["ik", "0.12", "0.10", "0.08", "0", "0", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = ik.solve(ik.Arm(), [0.12, 0.10, 0.08], [0, 0, 1])
    assert out["level"] == 5
    np.testing.assert_allclose(out["solutions"], res.solutions)
    assert len(out["ranges"]) == len(res.ranges)
    assert out["units"] == {"angles": "rad", "lengths": "m"}


def test_ik_text_prints_degrees_or_radians(capsys):
    assert main(["ik", "0.12", "0.10", "0.08", "0", "0", "1"]) == 0
    text = capsys.readouterr().out
    assert "level      5" in text and "in deg" in text and "s [" in text
    assert main(["ik", "0.12", "0.10", "0.08", "0", "0", "1", "--radians"]) == 0
    assert "in rad" in capsys.readouterr().out


def test_ik_degraded_and_bad_input(capsys):
    assert main(["ik", "0", "0", "0.5", "1", "0", "0"]) == 0
    assert "level      2" in capsys.readouterr().out
    assert main(["ik", "0", "0", "nan", "1", "0", "0"]) == 1
    assert "argument z: must be a finite number, got nan" in capsys.readouterr().err
    assert main(["ik", "0.1", "0", "0", "0", "0", "0"]) == 1
    assert "non-zero" in capsys.readouterr().err


def test_urdf_command_writes_a_robot(capsys):
    assert main(["urdf", "--lengths", "0.04", "0.06", "0.045", "0.05", "0.07", "0.04", "0.03"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("<?xml") and text.count("<joint ") == 7
