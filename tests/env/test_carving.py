import numpy as np
import pytest

from tentacle.env import carve_links, load_carved_links
from tentacle.env.carving import ABS_DENSITY_KG_M3
from tentacle.env.links import N_LINKS, relative_link_transform
from tentacle.ik import Arm

import fcl
import manifold3d  # noqa: F401  (the boolean engine carving needs)


def _bvh(v, f):
    g = fcl.BVHModel()
    g.beginModel(len(v), len(f))
    g.addSubModel(v, f)
    g.endModel()
    return fcl.CollisionObject(g, fcl.Transform())


@pytest.fixture(scope="module")
def links(carved_dir):
    return load_carved_links(carved_dir)


def test_files_volumes_and_masses(carved_dir):
    carved = carve_links(Arm(), step_deg=15.0)  # in memory this time
    assert len(carved.links) == N_LINKS
    for link in carved.links:
        assert 0 < link.volume_m3 < link.stock_volume_m3
        assert link.mass_kg == pytest.approx(link.volume_m3 * ABS_DENSITY_KG_M3)
    assert sorted(p.name for p in carved_dir.iterdir()) == ["cover.json"] + [f"l{k}.stl"
                                                                            for k in range(7)]
    import trimesh

    m = trimesh.load(str(carved_dir / "l3.stl"))
    assert m.is_watertight
    assert m.volume == pytest.approx(carved.links[3].volume_m3, rel=1e-6)


def test_adjacent_links_never_intersect_and_touch_at_the_limits(links):
    """Paper II-A.2: neighbours fit each other; dense sweep of each joint's full range."""
    arm = Arm()
    request = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_LIBCCD)
    rng = np.random.default_rng(0)
    for k in range(N_LINKS - 1):
        n = k + 1
        a, b = _bvh(*links[k]), _bvh(*links[n])
        m = arm.limits[k]  # joint k+1 joins links k and k+1
        thetas = np.concatenate([np.linspace(-m, m, 241), rng.uniform(-m, m, 60)])
        for th in thetas:
            T = relative_link_transform(arm, k, n, th)
            b.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            assert fcl.collide(a, b, request, fcl.CollisionResult()) == 0, (k, n, th)
        gaps = []
        for th in (-m, 0.0, m):
            T = relative_link_transform(arm, k, n, th)
            b.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            gaps.append(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))
        # Folded up at the limits they nearly touch (both links are carved, and the coarse
        # 15-degree sweep adds its bulge); straight they are far apart.
        assert 0.0 <= gaps[0] < 5e-3 and 0.0 <= gaps[2] < 5e-3, (k, gaps)
        assert max(gaps[0], gaps[2]) < 0.25 * gaps[1], (k, gaps)


def test_bad_parameters():
    with pytest.raises(ValueError):
        carve_links(Arm(), half_width_m=0.0)
    with pytest.raises(ValueError):
        carve_links(Arm(), step_deg=90.0)


def test_cli_carve(tmp_path, capsys):
    from tentacle.cli import main

    assert main(["carve", "--out", str(tmp_path / "links"), "--step-deg", "15"]) == 0
    out = capsys.readouterr().out
    assert "total mass" in out and (tmp_path / "links" / "l6.stl").is_file()
    # the cover is written beside the STLs, its excess reported per link
    assert (tmp_path / "links" / "cover.json").is_file() and "excess mm" in out
    from tentacle.env import CollisionChecker, Scene

    chk = CollisionChecker(Scene("empty"), Arm(), model="carved", link_meshes=tmp_path / "links")
    assert chk.is_valid(np.zeros(6))
