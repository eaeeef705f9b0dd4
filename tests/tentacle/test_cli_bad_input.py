"""Bad input over every sub-command (issue 16): exit code 1, one line on stderr that names the
field, no traceback, and no file left behind.

Each row is run in-process through ``tentacle.cli.main`` in an empty working folder; every
output path points into it, and the inputs (scenes, plans, configs) live elsewhere.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tentacle.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "examples" / "scenes" / "shelf-01.yaml")
TARGET = "cell01-back"
PLAN = str(ROOT / "tests" / "driver" / "data" / "example_plan.json")
POSE = ["0.12", "0.10", "0.08", "0", "0", "1"]
SIM = ["--port", "sim"]


def _inputs(folder: Path) -> dict:
    """Bad input files, written outside the working folder."""
    folder.mkdir(parents=True, exist_ok=True)
    bench = (ROOT / "benchmarks" / "configs" / "smoke.yaml").read_text()
    (folder / "huge.yaml").write_text(bench.replace("repeats: 1", "repeats: 100000000"))
    (folder / "notjson.json").write_text("{not json")
    data = json.loads(Path(PLAN).read_text())
    data["path"][1][1] = float("nan")
    (folder / "nanplan.json").write_text(json.dumps(data))
    (folder / "nancal.json").write_text(
        '{"schema": "tentacle.calibration/1", "offsets_rad": [0, NaN, 0, 0, 0, 0], "servo_ids": [1, 2, 3, 4, 5, 6]}')
    return {k: str(folder / k) for k in ("huge.yaml", "notjson.json", "nanplan.json", "nancal.json")}


# (argv, words that the one line must contain); "{name}" is replaced by an input file.
CASES = [
    ([], "required"),
    (["fly"], "invalid choice"),
    # ik / urdf
    (["ik", "1e300", "0", "0", "0", "0", "1"], "position must lie within"),
    (["ik", "0.1", "0", "0", "0", "0", "0"], "direction must be non-zero"),
    (["ik", "x", *POSE[1:]], "argument x"),
    (["ik", *POSE, "--lengths", *["0.05"] * 6, "-1"], "argument --lengths"),
    (["ik", *POSE, "--limits-deg", *["90"] * 5, "200"], "argument --limits-deg"),
    (["urdf", "--name", "a b<"], "argument --name"),
    # plan
    (["plan", SCENE, "--target", "nope"], "--target: scene 'shelf-01' has no target 'nope'"),
    (["plan", SCENE, "--target", TARGET, "--time", "-1"], "argument --time"),
    (["plan", SCENE, "--target", TARGET, "--time", "1e9"], "argument --time"),
    (["plan", SCENE, "--target", TARGET, "--planner", "Nope"], "--planner: unknown planner"),
    (["plan", SCENE, "--target", TARGET, "--strategy", "best"], "--strategy: unknown strategy"),
    (["plan", SCENE, "--target", TARGET, "--png", "nodir/p.png"], "argument --png"),
    (["plan", SCENE, "--target", TARGET, "--out", "p.txt"], "argument --out"),
    (["plan", SCENE, "--target", TARGET, "--param", "range"], "--param wants NAME=VALUE"),
    (["plan", SCENE, "--target", TARGET, "--seed", "-3"], "argument --seed"),
    (["plan", SCENE, "--target", TARGET, "--model", "voxels"], "argument --model"),
    (["plan", "missing.yaml", "--target", TARGET], "missing.yaml"),
    (["plan", SCENE, "--pose", "0.1", "0", "1.1", "0", "0", "inf"], "argument --pose"),
    # execute
    (["execute", PLAN, *SIM, "--rate", "1e8"], "argument --rate"),
    (["execute", PLAN, *SIM, "--rate", "0"], "argument --rate"),
    (["execute", PLAN, *SIM, "--read-rate", "-1"], "argument --read-rate"),
    (["execute", PLAN, *SIM, "--ids", "1,2,3"], "argument --ids"),
    (["execute", PLAN, *SIM, "--baud", "12"], "argument --baud"),
    (["execute", PLAN, *SIM, "--sim-start", "1,2"], "argument --sim-start"),
    (["execute", PLAN, "--port", "/dev/ttyUSB9", "--sim-start", "0,0,0,0,0,0"], "--sim-start needs --port sim"),
    (["execute", "no-such.json", *SIM], "no-such.json"),
    (["execute", "{notjson.json}", *SIM], "notjson.json"),
    (["execute", "{nanplan.json}", *SIM, "--no-scene-check"], "NaN is not a number"),
    (["execute", PLAN, *SIM], "names no scene"),
    (["execute", PLAN, "--port", "/dev/ttyUSB9", "--no-scene-check"], "tentacle calibrate --port /dev/ttyUSB9"),
    (["execute", PLAN, *SIM, "--no-scene-check", "--calibration", "{nancal.json}"],
     "offsets_rad must be 6 finite values (radians), got [0, nan, 0, 0, 0, 0]"),
    (["execute", PLAN, *SIM, "--no-scene-check", "--mode", "blended"], "--mode blended"),
    # calibrate / servo
    (["calibrate", *SIM, "--output", "nodir/c.json"], "argument --output"),
    (["calibrate", *SIM, "--output", "c.txt"], "argument --output"),
    (["servo", "ping", *SIM, "--protocol", "3"], "argument --protocol"),
    (["servo", "spin", *SIM], "argument action"),
    # scene
    (["scene", "generate", "forest", "-o", "s.yaml"], "unknown scene family 'forest'"),
    (["scene", "generate", "shelf", "-o", "s.txt"], "argument -o/--out"),
    (["scene", "generate", "shelf", "-o", "s.yaml", "--png", "nodir/x.png"], "argument --png"),
    (["scene", "generate", "shelf", "-o", "s.yaml", "--targets", "0"], "argument --targets"),
    (["scene", "generate", "shelf", "-o", "s.yaml", "--seed", "x"], "argument --seed"),
    (["scene", "show", SCENE, "-o", "x.jpg"], "argument -o/--out"),
    (["scene", "check", "missing.yaml"], "missing.yaml"),
    # carve
    (["carve", "--out", "links", "--step-deg", "0.001"], "argument --step-deg"),
    (["carve", "--out", "links", "--half-width-mm", "0"], "argument --half-width-mm"),
    (["carve", "--out", "nodir/sub/links"], "argument --out"),
    # view / render
    (["view", SCENE, "--port", "70000"], "argument --port"),
    (["view", "missing.yaml"], "missing.yaml"),
    (["render", SCENE, "-o", "x.txt"], "argument -o/--out"),
    (["render", SCENE, "-o", "x.png", "--size", "1x1"], "argument --size"),
    (["render", SCENE, "-o", "x.png", "--view", "front"], "argument --view"),
    (["render", SCENE, "-o", "x.png", "--target", "nope"], "nope"),
    # track
    (["track", SCENE, "--target", "nope"], "--target: scene 'shelf-01' has no target 'nope'"),
    (["track", SCENE, "--target", TARGET, "--duration", "1e7"], "argument --duration"),
    (["track", SCENE, "--target", TARGET, "--rate", "1e7"], "argument --rate"),
    (["track", SCENE, "--target", TARGET, "--duration", "3600", "--rate", "1000"], "--duration 3600 s"),
    (["track", SCENE, "--target", TARGET, "--motion", "missing.csv"], "missing.csv"),
    (["track", SCENE, "--target", TARGET, "--view", "0"], "argument --view"),
    (["track", SCENE, "--target", TARGET, "--out", "t.txt"], "argument --out"),
    (["track", SCENE, "--target", TARGET, "--png", "nodir/t.png"], "argument --png"),
    (["track", SCENE, "--target", TARGET, "--port", "/dev/ttyUSB9"], "tentacle calibrate --port /dev/ttyUSB9"),
    (["track", SCENE, "--target", TARGET, "--port", "/dev/ttyNOPE", "--calibration", "{nancal.json}"],
     "offsets_rad must be 6 finite values"),
    (["servo", "ping", "--port", "/dev/ttyNOPE"], "cannot open port /dev/ttyNOPE"),
    # bench
    (["bench", "{huge.yaml}", "-o", "b"], "repeats: must be at most 10000"),
    (["bench", "{huge.yaml}", "-o", "b", "--repeats", "100000000"], "--repeats must be in 1..10000"),
    (["bench", "{huge.yaml}", "-o", "b", "--time-limit", "0"], "--time-limit must be in (0, 3600] s"),
    (["bench", "{huge.yaml}", "-o", "b", "-j", "0"], "--workers must be in 1..256"),
    (["bench", "{huge.yaml}", "-o", "nodir/b"], "parent folder does not exist"),
    (["bench", "missing.yaml", "-o", "b"], "missing.yaml"),
]


def _id(case) -> str:
    argv, _ = case
    return " ".join(a if "/" not in a else Path(a).name for a in argv)[:60] or "no-args"


@pytest.mark.parametrize("argv, words", CASES, ids=[_id(c) for c in CASES])
def test_bad_input_gets_one_line_and_exit_1(argv, words, tmp_path, monkeypatch, capsys):
    files = _inputs(tmp_path / "inputs")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("TENTACLE_CALIBRATION", str(tmp_path / "inputs" / "no-calibration.json"))
    argv = [files[a[1:-1]] if a.startswith("{") else a for a in argv]
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 1, err
    assert "Traceback" not in err and "bug" not in err
    assert len(lines) == 1, err
    assert words in lines[0]
    assert list(work.rglob("*")) == [], "a failed command left a file"


# Papercuts of issue 22 item 8: each was accepted (or named one joint on stdout) before.
PAPERCUTS = [
    (["track", SCENE, "--target", TARGET, "--rate", "1e-6", "--duration", "2"],
     "--rate 1e-06 Hz is one cycle every 1e+06 s, longer than the 2 s to track"),
    (["plan", SCENE, "--target", TARGET, "--param", "range=-1", "--out", "p.json"],
     "planner RRTConnect: range must be a finite number in [0, inf), got -1"),
    (["plan", SCENE, "--target", TARGET, "--planner", "RRT", "--param", "goal_bias=nan", "--out", "p.json"],
     "goal_bias must be a finite number in [0, 1]"),
    (["execute", PLAN, *SIM, "--sim-start", "9,9,9,9,9,9"],
     "--sim-start: 6 of 6 joints outside their limits: joint 1 at 9 rad (limit +-2.356), joint 2 at 9 rad"),
    (["execute", PLAN, *SIM, "--sim-start=0,0,2.5,0,-2.7,0"],
     "--sim-start: 2 of 6 joints outside their limits: joint 3 at 2.5 rad (limit +-2.356), "
     "joint 5 at -2.7 rad (limit +-2.618)"),
    (["scene", "generate", "shelf", "-o", "s.yaml", "--targets", "65"], "must be an integer in [1, 64]"),
]


@pytest.mark.parametrize("argv, words", PAPERCUTS, ids=[_id(c) for c in PAPERCUTS])
def test_papercuts_are_refused_on_stderr(argv, words, tmp_path, monkeypatch, capsys):
    test_bad_input_gets_one_line_and_exit_1(argv, words, tmp_path, monkeypatch, capsys)


def test_sim_start_is_refused_before_the_bus_opens(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["execute", PLAN, *SIM, "--sim-start", "9,9,9,9,9,9"]) == 1
    assert capsys.readouterr().out == ""  # no "simulated bus on ...", no "stopped: ... joint 4"


def test_targets_help_states_the_generators_limit(capsys):
    from tentacle.commands.scene import MAX_TARGETS
    from tentacle.env.family_params import COMMON

    assert MAX_TARGETS == COMMON["targets"].hi
    assert main(["scene", "generate", "--help"]) == 0
    assert f"1..{MAX_TARGETS}" in " ".join(capsys.readouterr().out.split())
