"""``tentacle execute`` after issue 22: one reader, one pre-flight, a copied plan that still
finds its scene, a bad control rate in one line, and the tour's durations as `tour` said."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from tentacle.cli import main
from tests.tentacle.conftest import SCENE, make_plan

SIM = ["--port", "sim", "--dry-run"]


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def placed(tmp_path_factory):
    """A plan in plans/ whose scene lives in scenes/ (a relative path up and over)."""
    root = tmp_path_factory.mktemp("placed")
    (root / "scenes").mkdir()
    (root / "plans").mkdir()
    scene = root / "scenes" / SCENE.name
    shutil.copy(SCENE, scene)
    plan = root / "plans" / "plan.json"
    make_plan(scene, plan)
    return root, scene, plan


def test_a_bad_rate_is_one_line_and_exit_1(placed, capsys):
    _, _, plan = placed
    rc, out, err = _run(capsys, "execute", plan, *SIM, "--rate", "1e-6")
    assert rc == 1 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--rate" in err and "Traceback" not in err


def test_a_copied_plan_still_finds_its_scene(placed, tmp_path, capsys):
    """Written by the planner's writer, the file holds the scene's absolute path beside the
    relative one; copied elsewhere the relative one breaks, the absolute one holds."""
    from tentacle import planner

    root, scene, plan = placed
    written = tmp_path / "w" / "plan.json"
    written.parent.mkdir()
    planner.write_plan(planner.read_plan(plan), written, scene_path=scene)
    data = json.loads(written.read_text())
    assert data["scene_absolute"] == str(scene.resolve())
    copied = tmp_path / "elsewhere" / "deeper" / "plan.json"
    copied.parent.mkdir(parents=True)
    shutil.copy(written, copied)
    assert not (copied.parent / data["scene"]).exists()  # the relative path is broken
    assert planner.read_plan(copied).scene_path == scene.resolve()
    rc, out, err = _run(capsys, "execute", copied, *SIM)
    assert rc == 0, out + err
    assert "collision-free in its scene" in out
    png = tmp_path / "copied.png"
    rc, out, err = _run(capsys, "render", copied, "-o", png)
    assert rc == 0 and png.is_file(), out + err


def test_an_old_copied_plan_resolves_against_the_working_directory(placed, tmp_path, capsys,
                                                                   monkeypatch):
    """A file without ``scene_absolute`` (written before it existed): its folder first, then
    the working directory."""
    root, scene, plan = placed
    data = json.loads(plan.read_text())
    assert "scene_absolute" not in data
    copied = tmp_path / "old" / "plan.json"
    copied.parent.mkdir()
    shutil.copy(plan, copied)
    rc, _, err = _run(capsys, "execute", copied, *SIM)
    assert rc == 1 and "does not exist" in err  # neither beside it nor from here
    monkeypatch.chdir(root / "plans")  # where the relative path holds
    rc, out, err = _run(capsys, "execute", copied, *SIM)
    assert rc == 0, out + err


def test_the_dry_run_uses_the_one_preflight(placed, capsys, monkeypatch):
    """The dry run's verdict is driver.preflight's (the function driver.execute calls)."""
    import tentacle.driver as driver

    _, _, plan = placed
    calls = []
    real = driver.preflight

    def spy(*args, **kwargs):
        calls.append(kwargs.get("read_position"))
        return real(*args, **kwargs)

    monkeypatch.setattr(driver, "preflight", spy)
    rc, out, err = _run(capsys, "execute", plan, *SIM)
    assert rc == 0, out + err
    assert calls == [None]  # once, without the arm's position


def test_read_motion_parses_the_file_once(placed, monkeypatch):
    import tentacle.planner.planfile as planfile
    from tentacle import planner

    _, _, plan = placed
    n = []
    real = planfile.json.loads

    def counting(*a, **k):
        n.append(1)
        return real(*a, **k)

    monkeypatch.setattr(planfile.json, "loads", counting)
    motion = planner.read_motion(plan)
    assert isinstance(motion, planner.Plan) and motion.solved and len(n) == 1


def test_read_motion_refuses_another_schema(tmp_path):
    from tentacle import planner

    f = tmp_path / "x.json"
    f.write_text(json.dumps({"schema": "tentacle.calibration/1"}))
    with pytest.raises(planner.PlanFileError, match=r"x.json: key 'schema': must be one of"):
        planner.read_motion(f)


# -- a tour: the durations `tour` prints are the ones `execute` runs -----------------------

@pytest.fixture(scope="module")
def tour_run(clutter, tmp_path_factory):
    import contextlib
    import io

    scene, _ = clutter
    folder = tmp_path_factory.mktemp("tour")
    scene_file = folder / "clutter.yaml"
    scene.save(scene_file)
    out = folder / "tour.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["tour", str(scene_file), "--seed", "4", "--out", str(out)]) == 0
    return out, buf.getvalue()


def test_tour_durations_are_the_executors(tour_run, capsys):
    from tentacle import planner
    from tentacle.driver import JointLimits, Transmission, time_parameterize

    out, table = tour_run
    tour = planner.read_tour(out)
    limits = JointLimits.from_servos(tour.arm, Transmission())
    for leg in tour.legs:  # what execute times: exact mode, default rate
        assert leg.duration_s == pytest.approx(
            time_parameterize(leg.path, limits, "exact", 100.0).duration_s, abs=1e-12)
    assert tour.duration_s == pytest.approx(sum(leg.duration_s for leg in tour.legs), abs=1e-9)
    said = float(re.search(r"\): ([0-9.]+) s of motion", table).group(1))
    rc, text, err = _run(capsys, "execute", out, *SIM)
    assert rc == 0, text + err
    runs = float(re.search(r"\(([0-9.]+) s of motion\)", text).group(1))
    assert said == runs == round(tour.duration_s, 2)
    rows = [float(line.split()[6]) for line in table.splitlines() if re.match(r"^\s*\d+ ", line)]
    np.testing.assert_allclose(rows, [round(leg.duration_s, 2) for leg in tour.legs], atol=1e-9)
