"""Every path that leaves the planner says how its edges were checked (issue 21, item 3):
``plan.json`` and ``tour.json`` hold ``edges`` and ``edge_resolution_rad``, the summaries
print them, and where edges were only sampled one warning line goes to stderr."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tentacle import env, planner
from tentacle.cli import main


def test_a_compiled_capsule_plan_is_certified_in_the_file_and_the_summary(clutter, tmp_path, capsys):
    scene, _ = clutter
    scene_file = tmp_path / "s.yaml"
    scene.save(scene_file)
    out = tmp_path / "p.json"
    rc = main(["plan", str(scene_file), "--target", scene.targets[0].name, "--seed", "1",
               "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.out + cap.err
    data = json.loads(out.read_text())
    assert data["edges"] == "certified"
    assert data["edge_resolution_rad"] == pytest.approx(planner.PlanSettings().dense_resolution_rad)
    assert "edges certified" in cap.out and cap.err == ""
    back = planner.read_plan(out)
    assert back.edges == "certified" and back.edge_resolution_rad == data["edge_resolution_rad"]


def test_a_sampled_plan_says_so_and_the_cli_warns_once(clutter, arm, capsys):
    """The FCL back-end samples edges: the plan says "sampled", and so does its file."""
    from tentacle.commands.plan import warn_if_sampled

    scene, certified = clutter
    fcl = env.CollisionChecker(scene, arm, backend="fcl")
    assert env.edges_certified(certified) and not env.edges_certified(fcl)
    r = planner.plan(scene, scene.targets[0].name, rng=np.random.default_rng(1), checker=fcl,
                     arm=arm)
    assert r.edges == "sampled" and r.to_dict()["edges"] == "sampled"
    warn_if_sampled(r)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "only sampled" in err
    assert f"{r.edge_resolution_rad:g} rad" in err


def test_the_states_recheck_is_sampled_even_with_a_certifying_checker(clutter, arm):
    scene, checker = clutter
    r = planner.plan(scene, scene.targets[0].name, rng=np.random.default_rng(1), checker=checker,
                     arm=arm, settings=planner.PlanSettings(recheck="states"))
    assert r.solved and r.edges == "sampled"


def test_an_older_file_without_edges_reads_as_sampled(tmp_path):
    from pathlib import Path

    example = Path(__file__).parents[2] / "driver" / "data" / "example_plan.json"
    data = json.loads(example.read_text())
    assert "edges" not in data
    p = planner.read_plan(example)
    assert p.edges == "sampled" and p.edge_resolution_rad is None and p.min_clearance_m is None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**data, "edges": "proven"}))
    with pytest.raises(planner.PlanFileError, match="key 'edges'"):
        planner.read_plan(bad)
    bad.write_text(json.dumps({**data, "min_clearance_m": -1.0}))
    with pytest.raises(planner.PlanFileError, match="key 'min_clearance_m'"):
        planner.read_plan(bad)
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps({**data, "min_clearance_m": 0.002}))
    assert planner.read_plan(ok).min_clearance_m == 0.002


def test_plan_returns_the_type_the_file_holds(clutter, arm, tmp_path):
    """One Plan from plan() to plan.json and back: every field the file keeps survives."""
    scene, checker = clutter
    r = planner.plan(scene, scene.targets[0].name, rng=np.random.default_rng(2), checker=checker,
                     arm=arm)
    assert type(r) is planner.Plan
    back = planner.Plan.from_dict(json.loads(json.dumps(r.to_dict())))
    assert type(back) is planner.Plan and back.status is r.status
    for name in ("path", "path_raw", "start", "goal", "target_position", "achieved_direction",
                 "T_world_base"):
        np.testing.assert_allclose(getattr(back, name), getattr(r, name), atol=1e-12)
    assert back.statistics == r.statistics and back.edges == r.edges
    assert [c.source for c in back.candidates] == [c.source for c in r.candidates]
    for a, b in zip(back.candidates, r.candidates):
        assert (a.range is None) == (b.range is None)
        if a.range is not None:
            assert a.range.branch == b.range.branch and a.range.s_min == b.range.s_min


def test_a_tour_says_how_its_edges_were_checked(clutter, tmp_path, capsys):
    scene, _ = clutter
    scene_file = tmp_path / "s.yaml"
    scene.save(scene_file)
    out = tmp_path / "t.json"
    assert main(["tour", str(scene_file), "--seed", "4", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    data = json.loads(out.read_text())
    assert data["edges"] == "certified" and data["edge_resolution_rad"] > 0
    assert "edges certified" in cap.out and cap.err == ""
    assert planner.read_tour(out).edges == "certified"
