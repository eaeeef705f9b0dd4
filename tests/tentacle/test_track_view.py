"""``tentacle track --view``: the live view draws the arm on the moving base and the guidance."""

from __future__ import annotations

import numpy as np

from tentacle import env
from tentacle.driver import synthetic_hand_motion
from tentacle.driver.tracking import RECORD_DTYPE
from tentacle import content as content_mod
from tentacle.cli import main
from tentacle.viewer import TrackView
from tests.tentacle.cdp import free_port
from tests.tentacle.conftest import SCENE


def test_track_view_shows_the_arm_and_the_guidance_arrow():
    scene = env.Scene.load(SCENE)
    motion = synthetic_hand_motion(scene.T_world_base, 2.0, np.random.default_rng(0))
    view = TrackView(content_mod.load(SCENE, target="t1"), motion, port=free_port())
    try:
        rec = np.zeros((), dtype=RECORD_DTYPE)
        rec["time_s"] = motion.start_s + 0.5
        rec["level"] = 2
        rec["guidance_m"] = (0.05, 0.0, 0.0)
        view.update(rec)
        names = view.node_names()
        assert all(f"/track/arm/l{k}" in names for k in range(7))
        assert "/track/guidance" in names and "/track/base" in names
        # the arm sits on the base where the motion puts it at that time
        T = motion.pose(float(rec["time_s"]))
        np.testing.assert_allclose(view._arm.handles[1].position, T[:3, 3], atol=1e-6)
        rec["time_s"] += 0.5
        rec["level"] = 5
        view.update(rec)
        assert "/track/guidance" not in view.node_names()  # back at full reach: no arrow
    finally:
        view.close()


def test_track_command_with_view_runs_and_rejects_a_bad_port(capsys):
    port = free_port()
    assert main(["track", str(SCENE), "--target", "t1", "--duration", "0.3",
                 "--view", str(port)]) == 0
    out = capsys.readouterr().out
    assert f"live view at http://127.0.0.1:{port}" in out and "tracked 0.30 s" in out
    assert main(["track", str(SCENE), "--target", "t1", "--view", "0"]) == 1
    assert "argument --view: must be an integer in [1, 65535], got 0" in capsys.readouterr().err
