"""Speed of the compiled collision checker against the FCL backend, side by side (issue 11).

Run: ``python -m benchmarks.collision_speed [--seeds 0 1 2] [--objects 10 50 200 1000]
[--out FILE.csv]``. Scenes are the clutter family with ``--objects`` random objects (plus
the inspected ones), one with a >= 20,000-triangle trimesh mesh added, and the carved link
model at 50 objects. Mesh rows (issue 21): a 100,000-triangle part in the 50-object scene
against the same scene with the part's bounding box (a primitive) instead, both compiled
(``cost_vs_box``: batched states, and certified free edges passing within 20 mm of the
part), and the time to pack a ~1M-triangle mesh. Both backends get the same inputs in the same run; the FCL backend a
share of them (``--fcl-fraction``, it is slow). With capsules, the compiled checker also
runs as ``compiled-one-per-state`` (``sync_fraction=0``: certified edges evaluate one
element per state, the rule before the synchronised advancement). One row per (scene, model, query, backend):

- ``states``: ``is_valid_many`` on random configurations (best of ``--repeats``), and
  ``states_valid`` on configurations valid in that scene (every pair is examined);
- ``is_valid``: one ``is_valid`` call per configuration (median microseconds);
- ``edge_free``: ``check_motion`` of free edges whose largest joint step is
  ``--edge-rad`` (0.3 rad; free by the FCL backend at 0.01 rad), median microseconds;
- ``edges``: ``check_motions`` of random edges of that size, batched (rate).

The 1-minute load average is written beside every row: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from tentacle.benchmarks.rows import write_csv


def _best_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _median_call_us(fn, items) -> float:
    times = []
    for it in items:
        t0 = time.perf_counter()
        fn(*it)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def part_mesh(n_sections: int = 160):
    """A flange-like torus of 2 * 160 * 64 = 20,480 triangles (trimesh), metres."""
    import trimesh

    return trimesh.creation.torus(major_radius=0.05, minor_radius=0.012,
                                  major_sections=n_sections, minor_sections=64)


def with_mesh(scene):
    """``scene`` plus the part mesh placed in the arm's workspace."""
    from tentacle import env

    m = part_mesh()
    T = scene.T_world_base
    pos = T[:3, :3] @ np.array([0.12, -0.12, 0.06]) + T[:3, 3]
    obj = env.Mesh("part", tuple(pos), (0.4, 0.3, 0.0), file="part.stl",
                   vertices=np.asarray(m.vertices), faces=np.asarray(m.faces))
    return scene.replace(objects=scene.objects + (obj,))


def _inputs(rng, arm, checker, n_states: int, n_edges: int, edge_rad: float):
    lim = arm.limits_array
    Q = rng.uniform(-lim, lim, size=(n_states, 6))
    Qv = Q[checker.is_valid_many(Q)]
    starts = Qv[: 4 * n_edges]
    d = rng.normal(size=starts.shape)
    d *= edge_rad / np.abs(d).max(axis=1, keepdims=True)
    ends = np.clip(starts + d, -lim, lim)
    ok = np.isnan(checker.check_motions(starts, ends, 0.01))
    return Q, Qv, starts[ok][:n_edges], ends[ok][:n_edges], starts[:n_edges], ends[:n_edges]


def measure(scene, arm, model: str, args, rng) -> list[dict]:
    """Rows for one scene and model, both backends on the same inputs."""
    from tentacle import env

    chk = {b: env.CollisionChecker(scene, arm, model=model, backend=b) for b in ("compiled", "fcl")}
    if model == "capsules":  # the certified edges' previous rule, one element per state
        chk["compiled-one-per-state"] = env.CollisionChecker(scene, arm, sync_fraction=0.0)
    n_s, n_e = args.states, args.edges
    Q, Qv, E0, E1, R0, R1 = _inputs(rng, arm, chk["fcl"], min(n_s, 4000), n_e, args.edge_rad)
    Q = np.concatenate([Q, rng.uniform(-arm.limits_array, arm.limits_array, (n_s - len(Q), 6))])
    out = {}
    for b, c in chk.items():
        share = args.fcl_fraction if b == "fcl" else 1.0
        ns, nv = max(1, int(len(Q) * share)), max(1, int(len(Qv) * share))
        ne = max(1, int(len(E0) * share))
        # load every kernel (numba cache) outside the timings
        c.is_valid_many(Q[:8])
        c.is_valid(Qv[0])
        c.check_motion(E0[0], E1[0], 0.01)
        c.check_motions(R0[:2], R1[:2], 0.01)
        valid = c.is_valid_many(Q[:ns])
        t_states = _best_time(lambda: c.is_valid_many(Q[:ns]), args.repeats)
        r = {"states": (ns / t_states, valid.mean()),
             "states_valid": (nv / _best_time(lambda: c.is_valid_many(Qv[:nv]), args.repeats), 1.0),
             "is_valid": (_median_call_us(c.is_valid, [(q,) for q in Qv[:nv]]), 1.0),
             "edge_free": (_median_call_us(lambda a, b_: c.check_motion(a, b_, 0.01),
                                           list(zip(E0[:ne], E1[:ne]))),
                           float(np.mean([c.check_motion(a, b_, 0.01) is None
                                          for a, b_ in zip(E0[:ne], E1[:ne])]))),
             "edges": (ne / _best_time(lambda: c.check_motions(R0[:ne], R1[:ne], 0.01),
                                       args.repeats),
                       float(np.isnan(c.check_motions(R0[:ne], R1[:ne], 0.01)).mean()))}
        out[b] = r
    rows = []
    load = os.getloadavg()[0]
    for b in out:
        for query, (v, frac) in out[b].items():
            per_call = query in ("is_valid", "edge_free")
            base = out["fcl"][query][0]
            rows.append({
                "scene": scene.name, "n_objects": len(scene.objects), "model": model,
                "query": query, "backend": b,
                "rate_per_s": round(1e6 / v if per_call else v, 1),
                "us_per_query": round(v if per_call else 1e6 / v, 3),
                "speedup_vs_fcl": round(base / v if per_call else v / base, 2),
                "valid_fraction": round(float(frac), 3), "load_1min": round(load, 2)})
    return rows


def big_part(major_sections: int = 500, minor_sections: int = 100):
    """A 2 * 500 * 100 = 100,000-triangle torus part (trimesh), metres."""
    import trimesh

    return trimesh.creation.torus(major_radius=0.06, minor_radius=0.015,
                                  major_sections=major_sections, minor_sections=minor_sections)


def _part_and_box(scene, part):
    """``scene`` plus ``part`` in the workspace, and ``scene`` plus the part's bounding box
    (a primitive of the same pose) instead."""
    from tentacle import env

    T = scene.T_world_base
    pos = tuple(T[:3, :3] @ np.array([0.14, -0.1, 0.07]) + T[:3, 3])
    rpy = (0.4, 0.3, 0.0)
    lo, hi = part.bounds
    mesh = env.Mesh("part", pos, rpy, file="part.stl", vertices=np.asarray(part.vertices) -
                    0.5 * (lo + hi), faces=np.asarray(part.faces))
    box = env.Box("part", pos, rpy, size=tuple(hi - lo))
    return (scene.replace(objects=scene.objects + (mesh,), name=scene.name + "+part100k"),
            scene.replace(objects=scene.objects + (box,), name=scene.name + "+partbox"))


def measure_part(scene, arm, args, rng) -> list[dict]:
    """A 100k-triangle part against its bounding box (issue 21 targets): batched state
    checks on the same states, and certified free ``--edge-rad`` edges passing within
    20 mm of the part (median microseconds per ``check_motion``), compiled only."""
    from tentacle import env

    part = big_part()
    with_part, with_box = _part_and_box(scene, part)
    t0 = time.perf_counter()
    chk = {"mesh": env.CollisionChecker(with_part, arm)}
    build_s = time.perf_counter() - t0
    chk["box"] = env.CollisionChecker(with_box, arm)
    alone = env.CollisionChecker(env.Scene("part", objects=with_part.objects[-1:],
                                           base_position=scene.base_position,
                                           base_rpy=scene.base_rpy), arm)
    lim = arm.limits_array
    Q = rng.uniform(-lim, lim, size=(args.states, 6))
    valid = chk["mesh"].is_valid_many(Q)
    starts = Q[valid][: 20 * args.edges]
    d = rng.normal(size=starts.shape)
    d *= args.edge_rad / np.abs(d).max(axis=1, keepdims=True)
    ends = np.clip(starts + d, -lim, lim)
    free = np.isnan(chk["mesh"].check_motions(starts, ends))
    near = np.array([min(alone.clearance(a + s * (b - a)) for s in np.linspace(0, 1, 9))
                     < 0.02 for a, b in zip(starts, ends)])
    E = [(a, b) for a, b in zip(starts[free & near], ends[free & near])][: args.edges]
    rows = []
    load = round(os.getloadavg()[0], 2)
    res = {}
    for name, c in chk.items():
        c.is_valid_many(Q[:8])
        t = _best_time(lambda: c.is_valid_many(Q), args.repeats)
        us = _median_call_us(c.check_motion, E) if E else float("nan")
        res[name] = (t, us, float(np.mean([c.check_motion(a, b) is None for a, b in E]))
                     if E else float("nan"))
    for name, (t, us, frac) in res.items():
        base_t, base_us, _ = res["box"]
        rows.append({"scene": scene.name + "+part100k", "n_objects": len(scene.objects) + 1,
                     "model": "capsules", "query": "states", "backend": f"compiled-{name}",
                     "rate_per_s": round(len(Q) / t, 1), "us_per_query": round(1e6 * t / len(Q), 3),
                     "speedup_vs_fcl": "", "valid_fraction": round(float(valid.mean()), 3),
                     "load_1min": load, "cost_vs_box": round(t / base_t, 2)})
        rows.append({"scene": scene.name + "+part100k", "n_objects": len(scene.objects) + 1,
                     "model": "capsules", "query": f"edge_free_near_part({len(E)})",
                     "backend": f"compiled-{name}", "rate_per_s": round(1e6 / us, 1),
                     "us_per_query": round(us, 3), "speedup_vs_fcl": "",
                     "valid_fraction": round(frac, 3), "load_1min": load,
                     "cost_vs_box": round(us / base_us, 2)})
    rows.append({"scene": scene.name + "+part100k", "n_objects": len(scene.objects) + 1,
                 "model": "capsules", "query": "checker_setup_s", "backend": "compiled-mesh",
                 "rate_per_s": "", "us_per_query": round(1e6 * build_s, 1), "speedup_vs_fcl": "",
                 "valid_fraction": "", "load_1min": load, "cost_vs_box": ""})
    return rows


def mesh_build_rows(n_triangles: int = 1_000_000) -> list[dict]:
    """Seconds to pack a ~1M-triangle mesh for the compiled checker (BVH build and
    watertightness), best of 3 after a warm-up."""
    import trimesh

    from tentacle import env
    from tentacle.env.meshphase import build_mesh_tree, pack_meshes

    sub = int(np.ceil(np.log(n_triangles / 20) / np.log(4)))
    ball = trimesh.creation.icosphere(subdivisions=sub, radius=0.05)
    m = env.Mesh("ball", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), file="ball.stl",
                 vertices=np.asarray(ball.vertices), faces=np.asarray(ball.faces))
    tri = m.vertices[m.faces]
    build_mesh_tree(tri[:64])
    t_tree = _best_time(lambda: build_mesh_tree(tri), 3)
    t_pack = _best_time(lambda: pack_meshes([m]), 3)
    load = round(os.getloadavg()[0], 2)
    return [{"scene": f"icosphere{len(m.faces)}", "n_objects": 1, "model": "", "query": q,
             "backend": "compiled", "rate_per_s": "", "us_per_query": round(1e6 * t, 1),
             "speedup_vs_fcl": "", "valid_fraction": "", "load_1min": load, "cost_vs_box": ""}
            for q, t in (("mesh_bvh_build", t_tree), ("mesh_pack_with_watertight", t_pack))]


def main(argv=None) -> int:
    from tentacle import env
    from tentacle.ik import Arm

    ap = argparse.ArgumentParser(prog="python -m benchmarks.collision_speed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200, 1000])
    ap.add_argument("--states", type=int, default=20000, help="states per compiled trial")
    ap.add_argument("--edges", type=int, default=300, help="edges per compiled trial")
    ap.add_argument("--fcl-fraction", type=float, default=0.2,
                    help="the FCL backend gets this share of the inputs (it is slow)")
    ap.add_argument("--edge-rad", type=float, default=0.3, help="largest joint step of an edge")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-mesh", action="store_true", help="skip the mesh scene")
    ap.add_argument("--no-carved", action="store_true", help="skip the carved model")
    ap.add_argument("--no-part", action="store_true",
                    help="skip the 100k-triangle part against its bounding box")
    ap.add_argument("--only-mesh", action="store_true",
                    help="only the mesh rows: the part against its box and the 1M build")
    ap.add_argument("--out", default="benchmarks/results/collision_speed.csv")
    args = ap.parse_args(argv)

    arm = Arm()
    rows = [] if args.no_part else mesh_build_rows()
    for seed in args.seeds:
        if not args.no_part:
            scene = env.generate("clutter", seed, arm=arm, n_objects=50, certify=False)
            rows += measure_part(scene, arm, args, np.random.default_rng(4000 + seed))
        for n in ([] if args.only_mesh else args.objects):
            scene = env.generate("clutter", seed, arm=arm, n_objects=n, certify=False)
            rng = np.random.default_rng(1000 + seed)
            rows += measure(scene, arm, "capsules", args, rng)
            if n == 50 and not args.no_carved:
                rows += measure(scene, arm, "carved", args, np.random.default_rng(2000 + seed))
            if n == 50 and not args.no_mesh:
                rows += measure(with_mesh(scene).replace(name=scene.name + "+mesh"), arm,
                                "capsules", args, np.random.default_rng(3000 + seed))
            print(f"seed {seed}, {n} objects done", flush=True)
    for r in rows:
        r.setdefault("cost_vs_box", "")
    out = write_csv(args.out, rows)
    cols = ["scene", "n_objects", "model", "query", "backend", "rate_per_s", "us_per_query",
            "speedup_vs_fcl", "valid_fraction", "load_1min", "cost_vs_box"]
    print(" ".join(f"{c:>14}" for c in cols))
    for r in rows:
        print(" ".join(f"{str(r[c]):>14}" for c in cols))
    print(f"wrote {len(rows)} rows to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
