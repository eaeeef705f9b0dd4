"""Planning on every scene family with the compiled checker, paths re-checked densely by FCL.

The plans use the default (compiled, certified-edge) checker; each returned path is then
re-checked at 0.002 rad by the FCL backend (an independent narrow phase) and every edge
of it again by the compiled certified check. No timing is asserted (the budget is
generous so that a loaded machine does not fail the test).
"""

import numpy as np
import pytest

from tentacle import env
from tentacle import planner
from tentacle.ik import Arm
from tentacle.planner.plan import densify
from tests.conftest import generated_scene

ARM = Arm()


@pytest.mark.parametrize("family", list(env.FAMILIES))
def test_family_plans_are_densely_valid(family):
    scene = generated_scene(family, 0, arm=ARM)
    checker = env.CollisionChecker(scene, ARM)
    assert checker.backend == "compiled"
    r = planner.plan(scene, scene.targets[0].name, time_limit_s=10.0,
                     rng=np.random.default_rng(0), arm=ARM, checker=checker)
    assert r.solved, r.reason
    D = densify(r.path, 0.002)
    assert np.all(ARM.within_limits(D))
    reference = env.CollisionChecker(scene, ARM, backend="fcl")
    assert np.all(reference.is_valid_many(D))
    for q0, q1 in zip(r.path[:-1], r.path[1:]):
        assert checker.check_motion(q0, q1) is None
    assert r.statistics.setup_time_s == 0.0  # the checker was passed in


def test_plan_builds_the_backend_it_is_asked_for():
    scene = generated_scene("clutter", 1, arm=ARM)
    fast = planner.plan(scene, scene.targets[0].name, time_limit_s=10.0,
                        rng=np.random.default_rng(1), arm=ARM)
    old = planner.plan(scene, scene.targets[0].name, time_limit_s=10.0,
                       rng=np.random.default_rng(1), arm=ARM, backend="fcl")
    assert fast.solved and old.solved
    assert fast.statistics.setup_time_s > 0.0 and old.statistics.setup_time_s > 0.0
    with pytest.raises(ValueError, match="backend"):
        planner.plan(scene, scene.targets[0].name, arm=ARM, backend="spheres")
