import numpy as np
import pytest

import env
from env import FAMILIES, SceneError, generate, verify_scene
from ik import Arm

SEEDS = (0, 1)


@pytest.mark.parametrize("family", FAMILIES)
def test_generated_scenes_keep_their_guarantees(family):
    arm = Arm()
    for seed in SEEDS:
        scene = generate(family, seed, arm=arm)
        assert len(scene.targets) >= 1 and len(scene.objects) >= 1
        witnesses = verify_scene(scene, arm)  # raises if the start is invalid
        chk = env.CollisionChecker(scene, arm)
        for name, q in witnesses.items():
            assert q is not None, (family, seed, name)
            assert chk.is_valid(q)
            p, d = arm.fk(q)
            pb, db = scene.target_in_base(name)
            assert np.allclose(p, pb, atol=1e-6) and np.allclose(d, db, atol=1e-6)


@pytest.mark.parametrize("family", FAMILIES)
def test_deterministic_per_seed(family):
    a, b = generate(family, 3), generate(family, 3)
    assert a.to_dict() == b.to_dict()
    assert generate(family, 4).to_dict() != a.to_dict()


def test_parameters_and_errors(tmp_path):
    s = generate("clutter", 0, n_objects=50)
    assert len(s.objects) >= 50
    s = generate("shelf", 0, rows=3, cols=1, n_targets=2)
    assert len(s.targets) == 2 and sum(o.name.startswith("board") for o in s.objects) == 4
    with pytest.raises(ValueError, match="unknown scene family"):
        generate("forest", 0)
    with pytest.raises(SceneError):
        generate("cavity", 0, opening_m=0.001, max_attempts=2)
    # A generated scene survives the round trip through YAML.
    s.save(tmp_path / "s.yaml")
    assert env.Scene.load(tmp_path / "s.yaml") == s


def test_cli_generate_check_show(tmp_path, capsys):
    from tentacle.cli import main

    out = tmp_path / "pipes.yaml"
    assert main(["scene", "generate", "pipes", "--seed", "2", "-o", str(out)]) == 0
    assert main(["scene", "check", str(out)]) == 0
    assert "targets ok" in capsys.readouterr().out
    assert main(["scene", "show", str(out), "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["scene", "generate", "nope", "-o", str(out)]) == 1
