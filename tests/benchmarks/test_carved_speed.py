"""benchmarks.carved_speed: the "fold" query set and the rows of a small run."""

import numpy as np

from tentacle import env
from tentacle.benchmarks import carved_speed
from tentacle.ik import Arm

ARM = Arm()


def test_fold_states_are_free_only_for_the_carved_links(carved_dir):
    Q = carved_speed.fold_states(3, ARM, carved_dir, n=6)
    assert Q.shape == (6, 6)
    assert np.all(np.abs(Q) <= ARM.limits_array - carved_speed.FOLD_LIMIT_MARGIN_RAD)
    empty = env.Scene("empty")
    carved = env.CollisionChecker(empty, ARM, model="carved", link_meshes=carved_dir)
    assert carved.is_valid_many(Q).all()
    assert not env.CollisionChecker(empty, ARM).is_valid_many(Q).any()
    # the naive reference agrees that the capsules collide (with each other: no objects)
    assert not env.NaiveChecker(empty, ARM).is_valid_many(Q).any()
    assert np.array_equal(Q, carved_speed.fold_states(3, ARM, carved_dir, n=6))


def test_fold_scene_targets_are_the_folded_tool_poses(carved_dir):
    scene = carved_speed.fold_scene(3, ARM, carved_dir, n_targets=3)
    Q = carved_speed.fold_states(3, ARM, carved_dir, n=3)
    assert not scene.objects and len(scene.targets) == 3
    for t, q in zip(scene.targets, Q):
        p, d = ARM.fk(q)
        assert np.allclose(t.position, p, atol=1e-12) and np.allclose(t.direction, d, atol=1e-12)


def test_a_small_run_writes_both_models_per_query(carved_dir):
    rows = list(carved_speed.run_queries(["fold"], [3], "all-ranges", "RRTConnect", 0.3,
                                         carved_speed.MODELS, carved_dir, progress=False))
    assert len(rows) == 2 * carved_speed.FOLD_TARGETS
    assert {r["model"] for r in rows} == {"capsules", "carved"}
    assert all(r["edges"] == "certified" for r in rows)
    (s,) = carved_speed.summarise(rows)
    assert s["queries"] == carved_speed.FOLD_TARGETS
    solved = {m: {r["target"] for r in rows if r["model"] == m and r["solved"]}
              for m in ("capsules", "carved")}
    assert s["solved_carved"] == len(solved["carved"])
    assert s["only_carved"] == len(solved["carved"] - solved["capsules"])
