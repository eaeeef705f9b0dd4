"""``tentacle inspect`` (issue 25): a small part end to end, the coverage section, the picture,
exit 2 for a part nothing can see, and every bad input in one line with nothing written."""

from __future__ import annotations

import json

import pytest

from tentacle import env
from tentacle.cli import main
from tentacle.planner import read_tour

START = (2.05, 0.0, -2.05, 0.3, 1.85, -2.15)


def _scene(path, centre):
    scene = env.Scene("ball", base_position=(0.0, 0.0, 1.0), start=START,
                      objects=(env.Sphere("ball", centre, radius=0.025),))
    scene.save(path)
    return path


@pytest.fixture(scope="module")
def ball_file(tmp_path_factory):
    return _scene(tmp_path_factory.mktemp("inspect") / "ball.yaml", (0.16, 0.0, 0.92))


@pytest.fixture(scope="module")
def inspected(ball_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("tour") / "tour.json"
    png = out.with_suffix(".png")
    argv = ["inspect", str(ball_file), "--part", "ball", "--spacing", "0.008", "--time", "0.5",
            "--coverage", "0.9", "--seed", "4", "--out", str(out), "--png", str(png)]
    return main(argv), out, png


def test_a_coverable_part_gets_a_tour_that_sees_it(inspected, ball_file, capsys):
    rc, out, png = inspected
    assert rc == 0
    tour = read_tour(out, scene=env.Scene.load(ball_file))
    c = tour.coverage
    assert c.part == "ball" and c.covered >= 0.9 * c.coverable > 0
    assert c.samples == len(c.points) and c.camera.fov_deg == 60.0
    assert tour.legs and all(t.startswith("view-") for t in tour.order)
    data = json.loads(out.read_text())
    assert data["schema"] == "tentacle.tour/1"
    assert data["coverage"]["camera"] == {"fov_deg": 60.0, "standoff_min_m": 0.02,
                                          "standoff_max_m": 0.08, "incidence_deg": 60.0}
    assert png.is_file() and png.stat().st_size > 10_000


def test_the_command_prints_coverage_views_and_duration(ball_file, tmp_path, capsys):
    out = tmp_path / "t.json"
    rc = main(["inspect", str(ball_file), "--part", "ball", "--spacing", "0.01", "--time", "0.5",
               "--coverage", "0.5", "--seed", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "coverage:" in text and "views:" in text and "s of motion" in text


def test_render_colours_the_samples(inspected, tmp_path, capsys):
    _, out, _ = inspected
    png = tmp_path / "r.png"
    assert main(["render", str(out), "-o", str(png)]) == 0
    assert png.is_file()


def test_a_part_nothing_can_see_exits_2_with_the_figures(tmp_path, capsys):
    path = _scene(tmp_path / "far.yaml", (1.5, 0.0, 1.0))
    out = tmp_path / "t.json"
    rc = main(["inspect", str(path), "--part", "ball", "--spacing", "0.01", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 2
    assert "0 coverable" in text
    data = json.loads(out.read_text())
    assert data["coverage"]["coverable"] == 0 and data["legs"] == []


@pytest.mark.parametrize("extra, word", [
    (["--part", "nope"], "no object 'nope'"),
    (["--part", "ball", "--fov", "0"], "--fov"),
    (["--part", "ball", "--fov", "180"], "--fov"),
    (["--part", "ball", "--standoff", "0.05,0.05"], "--standoff"),
    (["--part", "ball", "--standoff", "-0.01,0.05"], "--standoff"),
    (["--part", "ball", "--standoff", "0.05"], "--standoff"),
    (["--part", "ball", "--incidence", "0"], "--incidence"),
    (["--part", "ball", "--incidence", "95"], "--incidence"),
    (["--part", "ball", "--spacing", "0"], "--spacing"),
    (["--part", "ball", "--spacing", "0.0001"], "limit of 20000"),
    (["--part", "ball", "--coverage", "0"], "--coverage"),
    (["--part", "ball", "--coverage", "1.2"], "--coverage"),
    (["--part", "ball", "--strategy", "zigzag"], "--strategy"),
])
def test_bad_input_is_one_line_and_exit_1(ball_file, tmp_path, capsys, extra, word):
    out = tmp_path / "t.json"
    rc = main(["inspect", str(ball_file), *extra, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and word in err[0], err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_tour_passes_the_executors_checks_on_the_simulated_bus(inspected, capsys):
    _, out, _ = inspected
    assert main(["execute", str(out), "--port", "sim", "--dry-run"]) == 0
    assert "collision-free in its scene" in capsys.readouterr().out


def test_view_shows_the_samples_by_state(inspected):
    """``tentacle view`` of an inspection tour: one point cloud per sample state present."""
    import numpy as np

    from tentacle import content as content_mod
    from tentacle.viewer import Viewer
    from tests.tentacle.cdp import free_port

    _, out, _ = inspected
    c = content_mod.load(out)
    v = Viewer(c, port=free_port())
    try:
        clouds = [n for n in v.node_names() if n.startswith("/coverage/")]
        states = set(np.asarray(c.coverage.state).tolist())
        assert len(clouds) == len(states) >= 2, (clouds, states)
        assert "/coverage/seen" in clouds
    finally:
        v.close()
