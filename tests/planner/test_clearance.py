"""PlanSettings.clearance_m: the margin of the checker plan() builds, kept by its paths."""

import numpy as np
import pytest

from tentacle import env, planner
from tentacle.ik import Arm
from tentacle.planner.errors import PlannerInputError

ARM = Arm()


def test_plan_keeps_the_margin_of_its_settings():
    scene = env.generate("shelf", 0)
    margin = 0.004
    settings = planner.PlanSettings(clearance_m=margin)
    exact = env.CollisionChecker(scene, ARM)
    r = planner.plan(scene, scene.targets[0].name, arm=ARM, settings=settings,
                     rng=np.random.default_rng(0), time_limit_s=1.0)
    assert r.solved
    assert env.path_clearance(r.path, exact) >= margin - 1e-12
    # the same path is refused by a checker asking for more than it keeps
    wider = env.CollisionChecker(scene, ARM, clearance_m=env.path_clearance(r.path, exact) + 1e-4)
    assert not np.all(np.isnan(wider.check_motions(r.path[:-1], r.path[1:], 0.02)))


@pytest.mark.parametrize("bad", [float("nan"), -0.001, 0.06, True])
def test_bad_clearance_setting_is_refused(bad):
    with pytest.raises(PlannerInputError, match="clearance_m"):
        planner.PlanSettings(clearance_m=bad)


def test_default_clearance():
    from tentacle.planner.settings import DEFAULT_CLEARANCE_M

    assert planner.PlanSettings().clearance_m == DEFAULT_CLEARANCE_M > 0.0


def test_a_tour_keeps_the_margin_of_its_settings():
    """Shelf legs pass within 0.5 mm without a margin, and keep 2 mm with one."""
    scene = env.generate("shelf", 0)
    names = [t.name for t in scene.targets[:2]]
    exact = env.CollisionChecker(scene, ARM)
    least = {}
    for margin in (0.0, 0.002):
        result = planner.plan_tour(scene, names, order="given", time_limit_s=0.5, arm=ARM,
                                   rng=np.random.default_rng(0),
                                   settings=planner.PlanSettings(clearance_m=margin))
        planned = [leg for leg in result.legs if len(leg.path) > 1]
        assert planned
        least[margin] = min(env.path_clearance(leg.path, exact) for leg in planned)
    assert least[0.0] < 0.002 <= least[0.002] + 1e-12
