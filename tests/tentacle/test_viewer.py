"""The viser viewer: its scene tree and controls, and a smoke test in headless Chromium."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tentacle import content as content_mod
from tentacle.viewer import Viewer
from tests.tentacle.cdp import free_port

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def viewer(plan_file):
    c = content_mod.load(plan_file)
    v = Viewer(c, host="127.0.0.1", port=free_port())
    v.connected = threading.Event()
    v.server.on_client_connect(lambda _client: v.connected.set())
    yield v
    v.close()


def expected_nodes(c) -> list[str]:
    names = [f"/scene/objects/{o.name}" for o in c.scene.objects]
    names += [f"/scene/targets/{t[0]}" for t in c.targets]
    names += [f"/ik/ghosts/g{i}/l{k}" for i in range(len(c.ik.ghosts)) for k in range(7)]
    names += [f"/ik/ranges/r{i}" for i in range(len(c.ik.ranges))]
    names += ["/ik/L", "/ik/base_plane", "/ik/tip_plane", "/scene/base",
              "/plan/tip_trace", "/plan/goal_arm/l6"] + [f"/plan/arm/l{k}" for k in range(7)]
    return names


def test_scene_tree_holds_every_part(viewer):
    c = viewer.content
    assert len(c.ik.ghosts) >= 1 and len(c.ik.ranges) == len(c.ik.ghosts)
    missing = sorted(set(expected_nodes(c)) - set(viewer.node_names()))
    assert not missing
    assert len(viewer.range_sliders) == len(c.ik.ranges)
    assert viewer.time_slider is not None and viewer.play_button is not None


def _link_positions(arm_nodes) -> np.ndarray:
    return np.array([h.position for h in arm_nodes.handles])


def test_range_slider_slides_l3_along_L_and_keeps_the_pose(viewer):
    c = viewer.content
    iv = c.ik
    target_p = c.targets[[t[0] for t in c.targets].index(c.target_name)][1]
    for i, seg in enumerate(iv.ranges):
        for s in np.linspace(seg.s_min, seg.s_max, 3):
            viewer.range_sliders[i].value = round(1e3 * s, 3)  # mm, as a user would
            q = iv.ghost_at(i, 1e-3 * viewer.range_sliders[i].value)
            expect = c.link_poses(q)[:, :3, 3]
            np.testing.assert_allclose(_link_positions(viewer.ghosts[i]), expect, atol=1e-9)
            np.testing.assert_allclose(c.world_points(q)[-1], target_p, atol=1e-6)
            j4 = c.world_points(q)[4]  # joint 4 lies on L at s
            foot, u = iv.foot_world, seg.branch[0] * iv.h_world
            np.testing.assert_allclose(j4, foot + 1e-3 * viewer.range_sliders[i].value * u,
                                       atol=1e-6)


def test_time_slider_moves_the_arm_along_the_trajectory(viewer):
    c, plan = viewer.content, viewer.content.plan
    viewer.time_slider.value = viewer.time_slider.max
    expect = c.link_poses(plan.path[-1])[:, :3, 3]
    np.testing.assert_allclose(_link_positions(viewer.plan_arm), expect, atol=1e-6)
    viewer.time_slider.value = 0.0
    expect = c.link_poses(plan.path[0])[:, :3, 3]
    np.testing.assert_allclose(_link_positions(viewer.plan_arm), expect, atol=1e-6)


def test_scene_without_plan_has_no_playback(tmp_path):
    from tests.tentacle.conftest import SCENE

    v = Viewer(content_mod.load(SCENE, target="t1"), port=free_port())
    try:
        names = v.node_names()
        assert "/ik/L" in names and not any(n.startswith("/plan") for n in names)
        assert v.time_slider is None
    finally:
        v.close()


def _drawn_fraction(shot) -> tuple[float, np.ndarray]:
    """Fraction of the 3-D view (below the notification, left of the control panel) that
    differs from its background colour, and that part of the screenshot."""
    import matplotlib.image

    img = matplotlib.image.imread(str(shot))[..., :3]
    assert img.shape[:2] == (768, 1024)
    view = img[160:740, 60:600]
    background = np.median(view.reshape(-1, 3), axis=0)
    return float((np.abs(view - background).max(axis=2) > 0.08).mean()), view


def test_page_renders_in_headless_chromium(viewer, tmp_path):
    from tests.tentacle.cdp import chromium_page

    # a test dependency (make sysdeps installs it): missing, the test fails rather than skips
    assert CHROMIUM.exists(), "Chromium is not installed at /usr/bin/chromium (make sysdeps)"

    c = viewer.content
    labels = [f"IK of {c.target_name}", "time (s)", "play / pause", "show ghosts and ranges",
              "Scene tree"] + [f"r{i} l3" for i in range(len(c.ik.ranges))]
    shot = tmp_path / "viewer.png"
    with chromium_page(str(CHROMIUM), viewer.url) as page:
        text = page.wait_for_text(labels)
        viewer.connected.wait(timeout=30)
        # The client fades the scene in; shoot until it has settled (or a deadline).
        end = time.monotonic() + 60.0
        while True:
            page.screenshot(shot)
            drawn, view = _drawn_fraction(shot)
            if drawn > 0.03 or time.monotonic() > end:
                break
            time.sleep(1.0)
    assert viewer.connected.is_set(), "the page never opened a websocket to the viewer"
    # The page built its scene tree and the control panel from what the server sent.
    for label in labels:
        assert label in text, f"{label!r} not on the page: {text[:500]!r}"
    assert view.shape == (580, 540, 3)
    assert drawn > 0.03, f"3-D view looks blank ({drawn:.1%} drawn)"
    assert view.std() > 0.02
