"""``tentacle plan``: exit codes, plan.json and the picture."""

from __future__ import annotations

import json

import pytest

from tentacle.cli import main


@pytest.fixture(scope="module")
def scene_file(clutter, tmp_path_factory):
    scene, _ = clutter
    path = tmp_path_factory.mktemp("scene") / "clutter.yaml"
    scene.save(path)
    return path


def test_solved_exits_0_and_writes_plan_and_png(scene_file, tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["plan", str(scene_file), "--target", "t0", "--seed", "1", "--time", "1",
               "--out", str(out), "--png", str(png)])
    assert rc == 0, capsys.readouterr()
    assert json.loads(out.read_text())["status"] == "solved"
    assert png.stat().st_size > 10_000
    assert "solved" in capsys.readouterr().out


def test_not_solved_exits_2_with_a_reason(clutter, tmp_path, capsys):
    scene, _ = clutter
    bad = tmp_path / "bad-start.yaml"
    scene.replace(start=(3.0,) * 6).save(bad)  # outside the joint limits
    out = tmp_path / "plan.json"
    rc = main(["plan", str(bad), "--target", "t0", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 2 and "not solved" in text and "limits" in text
    assert len(text.strip().splitlines()) == 1
    assert json.loads(out.read_text())["status"] == "invalid_start"


@pytest.mark.parametrize("extra", [["--target", "nope"], ["--target", "t0", "--planner", "X"],
                                   ["--target", "t0", "--strategy", "X"],
                                   ["--target", "t0", "--param", "bogus=1"],
                                   ["--target", "t0", "--time", "-1"]])
def test_bad_input_exits_1(scene_file, tmp_path, extra, capsys):
    rc = main(["plan", str(scene_file), "--out", str(tmp_path / "p.json"), *extra])
    assert rc == 1
    assert "error" in capsys.readouterr().err


def test_every_target_table(scene_file, tmp_path, capsys):
    rc = main(["plan", str(scene_file), "--all", "--seed", "2", "--out", str(tmp_path / "p.json")])
    text = capsys.readouterr().out
    assert rc in (0, 2) and "solved" in text
    assert len(list(tmp_path.glob("p-*.json"))) == 3


def _links_copy(carved_dir, tmp_path):
    import shutil

    links = tmp_path / "links"
    shutil.copytree(carved_dir, links)
    return links


def test_users_carved_links_are_planned_certified(scene_file, carved_dir, tmp_path, capsys):
    out = tmp_path / "plan.json"
    rc = main(["plan", str(scene_file), "--target", "t0", "--seed", "1", "--links",
               str(carved_dir), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    plan = json.loads(out.read_text())
    assert plan["model"] == "carved" and plan["edges"] == "certified"
    assert "edges certified" in text


@pytest.mark.parametrize("damage", ["cover", "stl", "missing", "capsules"])
def test_bad_carved_links_are_one_line_and_nothing_written(scene_file, carved_dir, tmp_path,
                                                           capsys, damage):
    """A cover that does not match its STL, an unreadable STL, no folder, or --links with
    --model capsules: one line naming the problem, exit 1, no plan file."""
    links = _links_copy(carved_dir, tmp_path)
    extra = []
    if damage == "cover":  # l0.stl replaced: its cover's hash no longer matches
        (links / "l0.stl").write_bytes((links / "l1.stl").read_bytes())
    elif damage == "stl":
        (links / "l3.stl").write_text("not an stl")
    elif damage == "missing":
        links = tmp_path / "nowhere"
    else:
        extra = ["--model", "capsules"]
    out = tmp_path / "plan.json"
    rc = main(["plan", str(scene_file), "--target", "t0", "--links", str(links), *extra,
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert ("links" in err or "l3.stl" in err or "l0" in err or "cover" in err), err
    assert not out.exists()
