"""``tentacle execute`` never moves through an obstacle because a file said so (issue 16).

A generated scene of every family is planned and executed on the simulated bus (which starts
at the plan's start); a hand-edited plan whose waypoint sits in an obstacle is refused by the
dry run and the real run alike, as are plans whose scene is missing or has changed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from tentacle import env
from tentacle import planner
from tentacle.planner.planfile import Plan
from tentacle.cli import main
from tests.conftest import generated_scene

FAMILIES = ("shelf", "pipes", "cavity", "occluded", "clutter")


def _plan_in(tmp_path, family: str, seed: int = 1):
    """A solved plan (and its scene file) of a generated scene of ``family``."""
    scene = generated_scene(family, seed)
    scene_file = tmp_path / f"{family}.yaml"
    scene.save(scene_file)
    for target in scene.targets:
        for attempt in range(3):
            res = planner.plan(scene, target.name, time_limit_s=2.0, rng=np.random.default_rng(attempt))
            if res.solved:
                out = tmp_path / f"{family}-plan.json"
                planner.write_plan(res, out, scene_path=scene_file, seed=attempt)
                return out, scene_file
    raise AssertionError(f"no target of the {family} scene could be planned")


def _run(capsys, *argv):
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def shelf_plan(tmp_path_factory):
    return _plan_in(tmp_path_factory.mktemp("shelf"), "shelf")


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_executes_on_the_simulated_bus(tmp_path, capsys, family):
    plan, _ = _plan_in(tmp_path, family)
    rc, out, err = _run(capsys, "execute", str(plan), "--port", "sim", "--mode", "blended")
    assert rc == 0, out + err
    assert "simulated arm at the plan's start" in out and "approach move" not in out
    final = np.array(out.split("final error (deg):")[1].split(), dtype=float)
    assert np.all(final < 0.5)
    # Not a TTY: a plain progress line a second of motion, and one at the end.
    ts = [float(line.split()[2].split("/")[0]) for line in out.splitlines() if line.startswith("trajectory t")]
    assert len(ts) >= 3 and all(b - a >= 1.0 - 1e-6 for a, b in zip(ts[:-2], ts[1:-1]))


def _colliding_copy(plan_file, tmp_path):
    """The plan with waypoint 1 moved into an obstacle (within the joint limits)."""
    pf = Plan.read(plan_file)
    checker = env.CollisionChecker(env.Scene.load(str(pf.scene_path)), pf.arm)
    rng = np.random.default_rng(0)
    data = json.loads(plan_file.read_text())
    for _ in range(5000):
        q = pf.path[1] + rng.normal(0.0, 0.5, 6)
        if np.all(np.abs(q) < 0.95 * pf.arm.limits_array) and not checker.is_valid(q):
            break
    else:
        raise AssertionError("found no colliding configuration near waypoint 1")
    data["path"][1] = q.tolist()
    if len(data["path"]) == 2:  # keep the goal: insert the colliding waypoint before it
        data["path"].insert(1, q.tolist())
    bad = tmp_path / "bad-plan.json"
    bad.write_text(json.dumps(data))
    return bad


@pytest.mark.parametrize("dry", [True, False], ids=["dry-run", "real-run"])
def test_a_colliding_waypoint_is_refused(shelf_plan, tmp_path, capsys, dry):
    plan, scene = shelf_plan
    bad = _colliding_copy(plan, tmp_path)
    # Put the plan next to its scene so the relative scene path still resolves.
    moved = scene.parent / "bad-plan.json"
    moved.write_text(bad.read_text())
    argv = ["execute", str(moved), "--port", "sim"] + (["--dry-run"] if dry else [])
    rc, out, err = _run(capsys, *argv)
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "the trajectory collides at t = " in lines[0] and "nothing was sent" in lines[0]
    assert "executed" not in out


def test_a_missing_scene_is_refused_unless_told(shelf_plan, tmp_path, capsys):
    plan, _ = shelf_plan
    data = json.loads(plan.read_text())
    data["scene"] = "gone.yaml"
    orphan = tmp_path / "orphan.json"
    orphan.write_text(json.dumps(data))
    rc, out, err = _run(capsys, "execute", str(orphan), "--port", "sim", "--dry-run")
    assert rc == 1 and "does not exist" in err and "--no-scene-check" in err
    rc, out, err = _run(capsys, "execute", str(orphan), "--port", "sim", "--dry-run", "--no-scene-check")
    assert rc == 0 and "NOT checked for collisions" in out and "warning" in err


def test_a_changed_scene_is_refused(shelf_plan, tmp_path, capsys):
    plan, scene_file = shelf_plan
    data = yaml.safe_load(scene_file.read_text())
    changed = tmp_path / scene_file.name
    data["start"] = [float(v) + 0.01 for v in data["start"]]
    for t in data["targets"]:
        t.pop("witness", None)  # witnesses start at the old start: they would not load
    changed.write_text(yaml.safe_dump(data))
    (tmp_path / plan.name).write_text(plan.read_text())
    rc, out, err = _run(capsys, "execute", str(tmp_path / plan.name), "--port", "sim", "--dry-run")
    assert rc == 1 and "differs from its scene's start" in err


def test_sim_start_elsewhere_exercises_the_checked_approach(shelf_plan, capsys):
    plan, _ = shelf_plan
    pf = Plan.read(plan)
    q = ",".join(f"{v:.9f}" for v in pf.path[1])  # the approach retraces the planner's first segment
    rc, out, err = _run(capsys, "execute", str(plan), "--port", "sim", "--sim-start", q)
    assert rc == 0, out + err
    assert "simulated arm at --sim-start" in out and "approach move:" in out
