import math

import numpy as np
import pytest

from tentacle import env
from tentacle.env import FAMILIES, SceneError, generate, verify_scene
from tentacle.env.families import READY_START
from tentacle.env.family_params import GenerationError
from tentacle.env.links import DEFAULT_RADIUS_M
from tentacle.env.scene import Box, Cylinder, Sphere
from tentacle.env.witness import check_witnesses
from tentacle.ik import Arm
from tests.conftest import generated_scene

SEEDS = (0, 1)
#: Families whose certification is quick enough to run for several seeds in the tests.
FAST = ("pipes", "occluded", "clutter")
#: Point spacing (m) of the independent clearance estimate; it overestimates by <= h / 2.
H = 2e-4


# ---------------------------------------------------------------------------------------
# An independent clearance estimate: dense points on the link axes (arm.joint_points),
# closed-form point distances in each object's frame. It never reads env.collision.
# ---------------------------------------------------------------------------------------

def _axis_points(arm, q):
    P = arm.joint_points(q)  # B0, J1..J6, T: link k runs from P[k] to P[k + 1]
    out = []
    for k in range(7):
        n = max(2, int(math.ceil(np.linalg.norm(P[k + 1] - P[k]) / H)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        out.append(P[k] + s * (P[k + 1] - P[k]))
    return out


def _point_distance(o, X_world):
    T = o.T_world_object
    X = (X_world - T[:3, 3]) @ T[:3, :3]
    if isinstance(o, Sphere):
        return np.linalg.norm(X, axis=1) - o.radius
    if isinstance(o, Box):
        h = 0.5 * np.asarray(o.size)
        q = np.abs(X) - h
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    assert isinstance(o, Cylinder)
    r = np.linalg.norm(X[:, :2], axis=1) - o.radius
    z = np.abs(X[:, 2]) - 0.5 * o.length
    return np.hypot(np.maximum(r, 0), np.maximum(z, 0)) + np.minimum(np.maximum(r, z), 0)


def independent_clearance(scene, arm, q) -> float:
    pts = _axis_points(arm, q)
    T = scene.T_world_base
    world = [p @ T[:3, :3].T + T[:3, 3] for p in pts]
    best = math.inf
    for o in scene.objects:
        for X in world:
            best = min(best, float(_point_distance(o, X).min()) - DEFAULT_RADIUS_M)
    for i in range(7):
        for j in range(i + 2, 7):
            d = np.linalg.norm(pts[i][:, None] - pts[j][None], axis=2).min()
            best = min(best, float(d) - 2 * DEFAULT_RADIUS_M)
    return best


def assert_margins(scene, arm, q, clearance_m=0.005, margin_deg=3.0):
    assert np.all(np.abs(q) <= arm.limits_array - math.radians(margin_deg) + 1e-12)
    # The estimate is >= the true distance and <= it + H/2, so a true clearance below
    # clearance_m - H would fail here.
    assert independent_clearance(scene, arm, q) >= clearance_m - H / 2, (scene.name, q)


def end_states(scene):
    return {t.name: t.witness_array[-1] for t in scene.targets if t.witness is not None}


# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("family", FAMILIES)
def test_generated_scenes_keep_their_margins(family):
    """Start and every target's end configuration: 5 mm clear, 3 degrees inside limits."""
    arm = Arm()
    certify = family in FAST
    for seed in SEEDS:
        scene = generate(family, seed, arm=arm, certify=certify)
        assert scene.start == READY_START
        assert len(scene.targets) >= 1 and len(scene.objects) >= 1
        assert_margins(scene, arm, scene.start_array)
        witnesses = verify_scene(scene, arm)  # raises if the start is invalid
        chk = env.CollisionChecker(scene, arm)
        for name, q in witnesses.items():
            assert q is not None, (family, seed, name)
            assert chk.is_valid(q)
            p, d = arm.fk(q)
            pb, db = scene.target_in_base(name)
            assert np.allclose(p, pb, atol=1e-6) and np.allclose(d, db, atol=1e-6)
        if certify:
            assert len(end_states(scene)) == len(scene.targets)
            for q in end_states(scene).values():
                assert_margins(scene, arm, q)
        else:
            assert all(t.witness is None for t in scene.targets)
            # Uncertified targets still have a configuration that keeps the margins.
            for t in scene.targets:
                goals = env.families.margin_goals(chk, scene, t.name)
                assert len(goals) >= 1
                assert_margins(scene, arm, goals[0])


@pytest.mark.parametrize("family", ("shelf", "cavity"))
def test_slow_families_certify(family):
    """One certified scene of each family whose witness search takes seconds."""
    arm = Arm()
    scene = generated_scene(family, 1, arm=arm)  # the scene other tests use too, made once
    assert all(t.witness is not None for t in scene.targets)
    for q in end_states(scene).values():
        assert_margins(scene, arm, q)
    _assert_witnesses_independently_valid(scene, arm)


def _assert_witnesses_independently_valid(scene, arm):
    """Every witness re-checked with the naive checker at a resolution finer than the rule."""
    naive = env.NaiveChecker(scene, arm)
    for t in scene.targets:
        W = t.witness_array
        assert np.allclose(W[0], scene.start_array, atol=1e-12)
        for a, b in zip(W[:-1], W[1:]):
            n = int(np.ceil(np.max(np.abs(b - a)) / 0.0025)) + 1
            Q = a + np.linspace(0, 1, n)[:, None] * (b - a)
            assert naive.is_valid_many(Q).all(), t.name
        p, d = arm.fk(W[-1])
        pb, db = scene.target_in_base(t.name)
        assert np.allclose(p, pb, atol=1e-6) and np.allclose(d, db, atol=1e-6)


@pytest.mark.parametrize("family", FAST)
def test_witnesses_are_valid_paths(family):
    arm = Arm()
    _assert_witnesses_independently_valid(generate(family, 2, arm=arm), arm)


def test_margin_parameters_are_kept():
    arm = Arm()
    scene = generate("clutter", 3, arm=arm, clearance_m=0.01, limit_margin_deg=10.0)
    assert_margins(scene, arm, scene.start_array, 0.01, 10.0)
    for q in end_states(scene).values():
        assert_margins(scene, arm, q, 0.01, 10.0)


@pytest.mark.parametrize("family", FAMILIES)
def test_deterministic_per_seed(family):
    a, b = generate(family, 3, certify=False), generate(family, 3, certify=False)
    assert a.to_dict() == b.to_dict()
    assert generate(family, 4, certify=False).to_dict() != a.to_dict()


def test_certification_is_deterministic_and_keeps_the_layout():
    a, b = generate("pipes", 5), generate("pipes", 5)
    assert a.to_dict() == b.to_dict()
    plain = generate("pipes", 5, certify=False)
    assert plain.objects == a.objects


@pytest.mark.parametrize("family,n", [("occluded", 8), ("pipes", 8), ("cavity", 8),
                                      ("shelf", 8), ("clutter", 8)])
def test_targets_parameter(family, n):
    s = generate(family, 0, targets=n, certify=False)
    assert len(s.targets) == n


def test_uncertified_targets_are_kept_and_said(caplog):
    # A budget far too short for any search beyond the straight motion.
    import logging

    with caplog.at_level(logging.INFO, logger="tentacle.env.families"):
        s = generate("cavity", 0, certify_time_s=0.01)
    missing = [t.name for t in s.targets if t.witness is None]
    text = caplog.text
    for name in missing:
        assert name in text
    if missing:
        assert "kept" in text and "uncertified" in text
    assert "replacing" in text or not missing


@pytest.mark.parametrize("params,words", [
    ({"foo": 1}, ["unknown parameter 'foo'"]),
    ({"n_objects": 1e8}, ["n_objects", "[0, 1000]"]),
    ({"n_objects": -5}, ["n_objects", "-5"]),
    ({"n_objects": "lots"}, ["n_objects", "'lots'"]),
    ({"clearance_m": -0.001}, ["clearance_m", "[0, 0.05]"]),
    ({"limit_margin_deg": 400}, ["limit_margin_deg"]),
    ({"targets": 0}, ["targets", "[1, 64]"]),
    ({"size_range_m": [0.05, 0.01]}, ["size_range_m", "lo <= hi"]),
    ({"certify": "yes"}, ["certify", "true or false"]),
])
def test_bad_parameters_are_refused_at_once(params, words):
    with pytest.raises(GenerationError) as exc:
        generate("clutter", 0, **params)
    assert isinstance(exc.value, SceneError) and isinstance(exc.value, ValueError)
    for w in words:
        assert w in str(exc.value)


def test_margin_beyond_a_joint_range_is_refused():
    small = Arm(limits=(0.5, 2.0, 2.0, 2.0, 2.0, 2.0))  # joint 1 only +-28.6 degrees
    with pytest.raises(GenerationError, match="limit_margin_deg"):
        generate("occluded", 0, arm=small, limit_margin_deg=30.0)


def test_parameters_and_errors(tmp_path):
    s = generate("clutter", 0, n_objects=50, certify=False)
    assert len(s.objects) >= 50
    s = generate("shelf", 0, rows=3, cols=1, n_targets=2, certify=False)
    assert len(s.targets) == 2 and sum(o.name.startswith("board") for o in s.objects) == 4
    with pytest.raises(ValueError, match="unknown scene family"):
        generate("forest", 0)
    with pytest.raises(GenerationError, match="targets or n_targets"):
        generate("shelf", 0, n_targets=2, targets=3)
    with pytest.raises(GenerationError, match="opening_m"):
        generate("cavity", 0, opening_m=0.2)
    with pytest.raises(SceneError):
        generate("cavity", 0, opening_m=0.02, max_attempts=2, certify=False)
    # A generated scene survives the round trip through YAML.
    s.save(tmp_path / "s.yaml")
    assert env.Scene.load(tmp_path / "s.yaml") == s


def test_certified_scene_round_trips_and_revalidates(tmp_path):
    s = generate("occluded", 0)
    s.save(tmp_path / "s.yaml")
    loaded = env.Scene.load(tmp_path / "s.yaml")
    assert loaded == s
    from tentacle.ik import Arm

    check_witnesses(loaded, env.CollisionChecker(loaded, Arm()))


def test_cli_generate_check_show(tmp_path, capsys):
    from tentacle.cli import main

    out = tmp_path / "pipes.yaml"
    assert main(["scene", "generate", "pipes", "--seed", "2", "-o", str(out)]) == 0
    assert "3 certified" in capsys.readouterr().out
    assert main(["scene", "check", str(out)]) == 0
    assert "targets ok" in capsys.readouterr().out
    assert main(["scene", "show", str(out), "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["scene", "generate", "pipes", "--no-certify", "-o", str(out)]) == 0
    assert "0 certified" in capsys.readouterr().out
    assert main(["scene", "generate", "nope", "-o", str(out)]) == 1


@pytest.mark.parametrize("param", ["foo=1", "n_objects=1e8", "n_objects=-5", "n_objects=lots",
                                   "rows"])
def test_cli_bad_params(tmp_path, capsys, param):
    from tentacle.cli import main

    out = tmp_path / "c.yaml"
    assert main(["scene", "generate", "clutter", "--param", param, "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert not out.exists()
