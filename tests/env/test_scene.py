import math

import numpy as np
import pytest
import yaml

from tentacle.env import Box, Capsule, Cylinder, Scene, SceneError, Sphere, Target
from tentacle.env.geometry import rotation_from_rpy
from tentacle.ik.errors import TentacleError

import trimesh
from tests.conftest import generated_scene


def _full_scene(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=10.0)  # millimetres
    (tmp_path / "parts").mkdir()
    mesh.export(str(tmp_path / "parts" / "ball.stl"))
    data = {
        "name": "all-types",
        "base": {"position": [0.1, 0.2, 0.3], "rpy": [0.1, 0.2, 0.3]},
        "start": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        "objects": [
            {"name": "top", "type": "box", "size": [0.1, 0.2, 0.3], "position": [1, 2, 3],
             "rpy": [0.1, 0, 0]},
            {"name": "pipe", "type": "cylinder", "radius": 0.02, "length": 0.3,
             "position": [0, 0, 1], "rpy": [0, 1.5, 0]},
            {"name": "knob", "type": "sphere", "radius": 0.01, "position": [0, 1, 0]},
            {"name": "rod", "type": "capsule", "radius": 0.01, "length": 0.1,
             "position": [0, 0, 0], "rpy": [0, 0, 1]},
            {"name": "part", "type": "mesh", "file": "parts/ball.stl", "scale": 0.001,
             "position": [0.2, 0, 0], "rpy": [0, 0, 0]},
        ],
        "targets": [{"name": "weld-3", "position": [0.2, 0.1, 0.0], "direction": [0, 0, 2]}],
    }
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, data


def test_round_trip_all_types(tmp_path):
    path, _ = _full_scene(tmp_path)
    scene = Scene.load(path)
    assert [o.type for o in scene.objects] == ["box", "cylinder", "sphere", "capsule", "mesh"]
    mesh = scene.object("part")
    assert np.allclose(np.abs(mesh.vertices).max(), 0.010, atol=1e-4)  # scaled to metres
    assert scene.target("weld-3").direction == (0.0, 0.0, 1.0)  # normalised
    out = tmp_path / "elsewhere" / "copy.yaml"
    out.parent.mkdir()
    scene.save(out)
    again = Scene.load(out)
    assert again == scene
    assert np.allclose(again.object("part").vertices, mesh.vertices)
    assert again.to_dict()["objects"][4]["file"] == "../parts/ball.stl"


def test_base_pose_and_target_in_base(tmp_path):
    path, _ = _full_scene(tmp_path)
    scene = Scene.load(path)
    T = scene.T_world_base
    assert np.allclose(T[:3, :3], rotation_from_rpy([0.1, 0.2, 0.3]))
    p, d = scene.target_in_base("weld-3")
    t = scene.target("weld-3")
    assert np.allclose(T[:3, :3] @ p + T[:3, 3], t.position)
    assert np.allclose(T[:3, :3] @ d, t.direction)
    with pytest.raises(KeyError):
        scene.target("nope")


def test_rpy_is_urdf_convention():
    r, p, y = 0.3, -0.4, 1.1
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    assert np.allclose(rotation_from_rpy([r, p, y]), Rz @ Ry @ Rx)


def test_default_start_is_zero(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: empty\n")
    s = Scene.load(p)
    assert s.start == (0.0,) * 6 and s.objects == () and s.targets == ()


def _write(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, words", [
    ("name: [unclosed\n", ["malformed YAML"]),
    ("- just\n- a list\n", ["mapping"]),
    ("objects: []\n", ["'name'", "missing"]),
    ("name: a\nobjects:\n  - {name: b, type: pyramid}\n", ["'b'", "'type'", "pyramid"]),
    ("name: a\nobjects:\n  - {name: b, type: box}\n", ["'b'", "'size'", "missing"]),
    ("name: a\nobjects:\n  - {name: b, type: box, size: [1, -1, 1]}\n", ["'b'", "size[1]", "positive"]),
    ("name: a\nobjects:\n  - {name: b, type: box, size: [1, 1]}\n", ["'b'", "'size'", "3 numbers"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, radius: -0.1}\n", ["'s'", "'radius'", "positive"]),
    ("name: a\nobjects:\n  - {name: c, type: cylinder, radius: 0.1, length: 0}\n", ["'c'", "'length'"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, radius: .nan}\n", ["'s'", "'radius'", "finite"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, radius: 0.1, position: [0, .nan, 0]}\n",
     ["'s'", "position[1]", "finite"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, raduis: 0.1}\n", ["'s'", "raduis"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, radius: '1'}\n", ["'s'", "'radius'", "number"]),
    ("name: a\nobjects:\n  - {name: s, type: sphere, radius: 1}\n  - {name: s, type: sphere, radius: 1}\n",
     ["'s'", "duplicate"]),
    ("name: a\nstart: [0, 0, 0]\n", ["'start'"]),
    ("name: a\nstart: [0, 0, 0, 0, 0, .inf]\n", ["start[5]", "finite"]),
    ("name: a\nbase: {position: [0, 0, .nan]}\n", ["base.position[2]"]),
    ("name: a\ntargets:\n  - {name: t, position: [0, 0, 0], direction: [0, 0, 0]}\n", ["'t'", "'direction'"]),
    ("name: a\ntargets:\n  - {name: t, position: [0, 0, 0]}\n", ["'t'", "'direction'", "missing"]),
    ("name: a\nbogus: 1\n", ["'bogus'"]),
    ("name: a\nobjects:\n  - {name: m, type: mesh, file: missing.stl}\n", ["'m'", "'file'", "not found"]),
])
def test_errors_name_file_object_field(tmp_path, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        Scene.load(p)
    msg = str(info.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, (w, msg)
    assert isinstance(info.value, TentacleError) and isinstance(info.value, ValueError)


def test_unreadable_and_degenerate_meshes(tmp_path):
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 this is not an stl")
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    for f in ("junk.stl", "flat.obj"):
        p = _write(tmp_path, f"name: a\nobjects:\n  - {{name: m, type: mesh, file: {f}}}\n")
        with pytest.raises(SceneError) as info:
            Scene.load(p)
        assert "'m'" in str(info.value) and "'file'" in str(info.value)


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="cannot read"):
        Scene.load(tmp_path / "nope.yaml")


def test_yaml_is_never_executed(tmp_path):
    p = _write(tmp_path, "name: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(SceneError, match="malformed YAML"):
        Scene.load(p)


def test_code_constructed_objects_normalise():
    b = Box("b", [1, 2, 3], size=np.array([0.1, 0.2, 0.3]))
    assert b.position == (1.0, 2.0, 3.0) and b.size == (0.1, 0.2, 0.3)
    t = Target("t", [0, 0, 0], [0, 3, 4])
    assert np.allclose(t.direction, (0, 0.6, 0.8))
    with pytest.raises(ValueError):
        Scene("s", objects=(b, b))
    assert Cylinder("c").type == "cylinder" and Capsule("c").type == "capsule"
    assert Sphere("s").type == "sphere"


# ---------------------------------------------------------------------------------------
# Witness paths (issue 12, item 3)
# ---------------------------------------------------------------------------------------

def _certified(tmp_path):
    from tentacle import env

    s = generated_scene("occluded", 1)
    assert s.targets[0].witness is not None
    return s


def _write_with_witness(tmp_path, scene, witness):
    import yaml

    d = scene.to_dict()
    d["targets"][0]["witness"] = witness
    p = tmp_path / "w.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_witness_round_trip_and_schema(tmp_path):
    s = _certified(tmp_path)
    s.save(tmp_path / "s.yaml")
    text = (tmp_path / "s.yaml").read_text()
    assert "witness:" in text
    loaded = Scene.load(tmp_path / "s.yaml")
    assert loaded.targets[0].witness == s.targets[0].witness
    assert loaded.targets[0].witness_array.shape[1] == 6


@pytest.mark.parametrize("bad,words", [
    ([[0, 1, 2, 3, 4]], ["witness[0]", "6 numbers"]),
    ("path", ["witness", "list of states"]),
    ([], ["witness", "list of states"]),
    ([[0, 0, 0, 0, 0, "x"]], ["witness[0][5]", "number"]),
])
def test_malformed_witness_names_target_and_state(tmp_path, bad, words):
    s = _certified(tmp_path)
    p = _write_with_witness(tmp_path, s, bad)
    with pytest.raises(SceneError) as exc:
        Scene.load(p)
    msg = str(exc.value)
    assert s.targets[0].name in msg
    for w in words:
        assert w in msg


def _certify(path):
    """Load (data only) and certify the witnesses with a checker of the default arm."""
    from tentacle import env
    from tentacle.ik import Arm

    scene = Scene.load(path)
    env.check_witnesses(scene, env.CollisionChecker(scene, Arm()), source=str(path))
    return scene


def test_colliding_witness_names_first_bad_state(tmp_path):
    s = _certified(tmp_path)
    W = [list(q) for q in s.targets[0].witness]
    # Straight into the block behind the plate: q = 0 points the arm along +x.
    W.insert(1, [0.0] * 6)
    p = _write_with_witness(tmp_path, s, W)
    with pytest.raises(SceneError, match=r"target 'hidden-\d+': witness state 1 collides"):
        _certify(p)
    # Loading alone reads the data and checks nothing that needs a collision model.
    assert Scene.load(p).targets[0].witness[1] == (0.0,) * 6


def test_witness_must_start_at_start_and_reach_the_target(tmp_path):
    s = _certified(tmp_path)
    W = [list(q) for q in s.targets[0].witness]
    with pytest.raises(SceneError, match="state 0 is not the scene's start"):
        _certify(_write_with_witness(tmp_path, s, W[1:] if len(W) > 1 else [[0.1] * 6]))
    with pytest.raises(SceneError, match="does not reach the target"):
        _certify(_write_with_witness(tmp_path, s, W[:-1] if len(W) > 2 else W[:1]))
    far = W + [[v + 0.5 for v in W[-1]]]
    with pytest.raises(SceneError, match="does not reach the target|outside"):
        _certify(_write_with_witness(tmp_path, s, far))


def test_replacing_start_or_objects_drops_witnesses(tmp_path):
    s = _certified(tmp_path)
    assert s.replace(name="other").targets[0].witness is not None
    for change in ({"start": (0.1,) * 6}, {"objects": ()}, {"base_rpy": (0.0, 0.0, 1.0)}):
        assert all(t.witness is None for t in s.replace(**change).targets)
    # Same values: nothing moved, witnesses kept.
    assert s.replace(start=s.start).targets[0].witness is not None
