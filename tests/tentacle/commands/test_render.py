"""``tentacle render``: pictures of a scene, an IK target and a plan, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tentacle import content as content_mod
from tentacle.cli import main
from tests.tentacle.conftest import SCENE


def _image(path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(str(path))[..., :3]


def _assert_picture(path, size):
    img = _image(path)
    assert img.shape[:2] == (size[1], size[0])
    # Darker than the light-grey panes of the 3-D axes: lines, objects, arms, text.
    drawn = np.abs(img - 1.0).max(axis=2) > 0.2
    assert drawn.mean() > 0.01, f"picture looks blank ({drawn.mean():.1%} drawn)"


def test_render_scene(tmp_path, capsys):
    out = tmp_path / "scene.png"
    assert main(["render", str(SCENE), "-o", str(out), "--no-ik"]) == 0
    _assert_picture(out, (960, 720))
    assert "scene.png" in capsys.readouterr().out


@pytest.mark.parametrize("view", ["iso", "top", "side"])
def test_render_ik_target(tmp_path, view):
    out = tmp_path / f"ik-{view}.png"
    assert main(["render", str(SCENE), "--target", "t1", "-o", str(out), "--view", view,
                 "--size", "640x480"]) == 0
    _assert_picture(out, (640, 480))


def test_render_plan(tmp_path, plan_file):
    out = tmp_path / "plan.png"
    assert main(["render", str(plan_file), "-o", str(out), "--size", "800x600"]) == 0
    _assert_picture(out, (800, 600))


def test_render_plan_with_carved_links(tmp_path, plan_file):
    """--carved draws the carved link meshes (the picture gains their brown faces)."""
    plain, carved = tmp_path / "plain.png", tmp_path / "carved.png"
    assert main(["render", str(plan_file), "-o", str(plain), "--size", "640x480"]) == 0
    assert main(["render", str(plan_file), "-o", str(carved), "--size", "640x480",
                 "--carved"]) == 0
    _assert_picture(carved, (640, 480))
    a, b = _image(plain), _image(carved)
    brown = (b[..., 0] > b[..., 2] + 0.08) & (b[..., 1] > b[..., 2])  # orange-brown pixels
    brown_before = (a[..., 0] > a[..., 2] + 0.08) & (a[..., 1] > a[..., 2])
    assert brown.sum() > brown_before.sum() + 200


def test_ik_view_geometry_follows_the_paper():
    """Ranges lie along L beside it; every ghost reaches the pose with joint 4 on L."""
    c = content_mod.load(SCENE, target="t0")
    iv = c.ik
    assert iv.level == 5 and len(iv.ranges) == len(iv.ghosts) > 0
    name, p, d = next(t for t in c.targets if t[0] == "t0")
    h, foot = iv.h_world, iv.foot_world
    for seg, q, br in zip(iv.ranges, iv.ghosts, iv.ghost_branches):
        assert br == seg.branch
        P = c.world_points(q)
        np.testing.assert_allclose(P[-1], p, atol=1e-6)
        s_mid = 0.5 * (seg.s_min + seg.s_max)
        np.testing.assert_allclose(P[4], foot + s_mid * seg.branch[0] * h, atol=1e-6)
        for e, s in zip(seg.ends_world, (seg.s_min, seg.s_max)):
            np.testing.assert_allclose(e, foot + s * seg.branch[0] * h, atol=1e-9)
        off = seg.drawn_world - seg.ends_world
        assert np.all(np.abs(off @ h) < 1e-9) and np.all(np.linalg.norm(off, axis=1) > 0)
    # L lies in the base plane (z = 0 of the base frame) and in the tip plane.
    T = c.T_world_base
    Lb = (iv.line_world - T[:3, 3]) @ T[:3, :3]
    np.testing.assert_allclose(Lb[:, 2], 0.0, atol=1e-12)


def test_distinct_branch_colours():
    from tentacle.branches import BRANCH_COLORS, branch_color

    assert len(set(BRANCH_COLORS.values())) == 8
    assert branch_color((1, -1, 1)) == BRANCH_COLORS[(1, -1, 1)]


@pytest.mark.parametrize("make, message", [
    (lambda d, pf, tp: tp / "missing.yaml", "no such file"),
    (lambda d, pf, tp: _write(tp / "notes.txt", "hello"), "expected a scene (.yaml) or a plan"),
    (lambda d, pf, tp: _write(tp / "broken.json", "{not json"), "not valid JSON"),
    (lambda d, pf, tp: _write(tp / "list.json", "[1, 2]"), "must be a JSON object"),
    (lambda d, pf, tp: _variant(pf, schema="tentacle.plan/0"), "key 'schema'"),
    (lambda d, pf, tp: _variant(pf, path=[[0.0] * 5, [0.0] * 5]), "key 'path'"),
    (lambda d, pf, tp: _variant(pf, start=[0.0] * 3), "key 'start'"),
    (lambda d, pf, tp: _variant(pf, arm=None), "key 'arm': missing"),
    (lambda d, pf, tp: _variant(pf, scene="nowhere.yaml"), "no scene file"),
    (lambda d, pf, tp: _write(tp / "bad.yaml", "name: x\nobjects: 7\n"), "bad.yaml"),
])
def test_bad_files_give_one_line_errors(make, message, plan_file, tmp_path, capsys):
    path = make(None, plan_file, tmp_path)
    assert main(["render", str(path), "-o", str(tmp_path / "x.png")]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x.png").exists()


def _write(path, text):
    path.write_text(text)
    return path


def _variant(plan_file, **changes):
    data = json.loads(plan_file.read_text())
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    path = plan_file.parent / f"variant-{abs(hash(json.dumps(changes)))}.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("args, message", [
    (["--target", "nope"], "has no target 'nope'"),
    (["--size", "big"], "argument --size: must be WIDTHxHEIGHT"),
    (["--size", "20x20"], "argument --size: width and height must be in [100, 8192] pixels"),
])
def test_bad_options(args, message, tmp_path, capsys):
    assert main(["render", str(SCENE), "-o", str(tmp_path / "x.png"), *args]) == 1
    assert message in capsys.readouterr().err


def test_plan_for_another_target_is_refused(plan_file, tmp_path, capsys):
    assert main(["render", str(plan_file), "--target", "t2", "-o",
                 str(tmp_path / "x.png")]) == 1
    assert "the plan is for target" in capsys.readouterr().err


def test_view_refuses_a_bad_port(capsys):
    assert main(["view", str(SCENE), "--port", "70000"]) == 1
    assert "--port" in capsys.readouterr().err
