"""Audit of the compiled mesh narrow phase against FCL on random segment-mesh pairs (issue 21, item 7).

Run: ``python -m benchmarks.mesh_audit [--pairs 100000] [--seed 0] [--out FILE.csv]``.
For each mesh type (box, icosphere, 48-sided cylinder, a 50,000-face torus and a
non-convex block with three through holes made with manifold3d) ``--pairs`` random
segments, about 60% of them within 4 mm of the surface: ``env.meshphase.seg_mesh_dist``
against FCL's exact mesh-mesh distance (the segment as a degenerate triangle, so FCL
uses its triangle-triangle distance, not GJK). One row per mesh type: pairs, pairs
within 1 um of contact, the largest disagreement beyond that band and the largest
over-estimate anywhere (both must stay below 1 um), and the time of each side.
tests/env/test_meshphase.py runs the same cases with fewer pairs.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tentacle.benchmarks.rows import write_csv

#: Pairs this close to contact (m) may disagree (both are exact methods near a contact).
CONTACT_BAND_M = 1e-6
#: Length (m) of the random segments: a link capsule's axis is 30-90 mm.
SEGMENT_LENGTH_M = (0.005, 0.08)


def audit_meshes() -> dict:
    """The issue's five mesh types, metres, each centred near the origin: name -> trimesh."""
    import manifold3d
    import trimesh

    block = manifold3d.Manifold.cube([0.08, 0.06, 0.05], center=True)
    for axis, r in ((0, 0.012), (1, 0.01), (2, 0.015)):
        hole = manifold3d.Manifold.cylinder(0.2, r, r, 40, center=True)
        if axis == 0:
            hole = hole.rotate([0.0, 90.0, 0.0])
        elif axis == 1:
            hole = hole.rotate([90.0, 0.0, 0.0])
        block = block - hole.translate([0.01 * axis - 0.01, 0.005, 0.0])
    out = block.to_mesh()
    holed = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    return {
        "box": trimesh.creation.box(extents=(0.06, 0.04, 0.03)),
        "icosphere": trimesh.creation.icosphere(subdivisions=3, radius=0.03),
        "cylinder48": trimesh.creation.cylinder(radius=0.02, height=0.06, sections=48),
        "torus50k": trimesh.creation.torus(major_radius=0.05, minor_radius=0.015,
                                           major_sections=250, minor_sections=100),
        "holed_block": holed,
    }


def random_pairs(mesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n segments (A, B (n, 3)) around ``mesh``: 60% through a point 1 mm inside to 4 mm
    outside its surface (along the face normal) running mostly along the surface, the rest
    anywhere in its box grown by 30 mm in any direction; lengths ``SEGMENT_LENGTH_M``."""
    n_near = int(0.6 * n)
    P, face = mesh.sample(n_near, return_index=True, seed=int(rng.integers(2**31)))
    N = mesh.face_normals[face]
    P = P + N * rng.uniform(-0.001, 0.004, (n_near, 1))
    lo, hi = mesh.bounds
    C = np.concatenate([P, rng.uniform(lo - 0.03, hi + 0.03, (n - n_near, 3))])
    d = rng.normal(size=(n, 3))
    # near the surface, mostly along it: the clearance then spreads over (0, 4 mm)
    d[:n_near] -= 0.9 * np.sum(d[:n_near] * N, axis=1, keepdims=True) * N
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    L = rng.uniform(*SEGMENT_LENGTH_M, n)
    # the near point sits anywhere along the segment, not only at its middle
    s = rng.uniform(0.0, 1.0, (n, 1))
    A = C - s * L[:, None] * d
    return A, A + L[:, None] * d


def compiled_distances(mesh, A, B) -> np.ndarray:
    """``env.meshphase`` distances of segments A-B to ``mesh`` (world = mesh frame)."""
    from tentacle.env.meshphase import build_mesh_tree, seg_mesh_dist_many

    tri_f, nf, ni = build_mesh_tree(np.asarray(mesh.vertices)[np.asarray(mesh.faces)])
    out = np.empty(len(A))
    seg_mesh_dist_many(np.ascontiguousarray(A), np.ascontiguousarray(B), 0, tri_f, nf, ni, out)
    return out


def fcl_distances(mesh, A, B) -> np.ndarray:
    """FCL's mesh-mesh distances (0 when they meet) of segments A-B to ``mesh``."""
    import fcl

    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
    model.endModel()
    obj = fcl.CollisionObject(model, fcl.Transform())
    request = fcl.DistanceRequest()
    tri = np.array([[0, 1, 2]], np.int32)
    out = np.empty(len(A))
    for n in range(len(A)):
        seg = fcl.BVHModel()
        seg.beginModel(3, 1)
        seg.addSubModel(np.array([A[n], B[n], B[n]]), tri)
        seg.endModel()
        out[n] = fcl.distance(fcl.CollisionObject(seg, fcl.Transform()), obj, request,
                              fcl.DistanceResult())
    return np.maximum(out, 0.0)


def compare(ours: np.ndarray, ref: np.ndarray) -> dict:
    """Agreement figures of two distance arrays (metres)."""
    decided = ref > CONTACT_BAND_M
    return {
        "pairs": len(ref),
        "near_4mm": int(np.sum(ref < 0.004)),
        "contact_band": int(np.sum(~decided)),
        "max_diff_beyond_band_m": float(np.max(np.abs(ours - ref)[decided], initial=0.0)),
        "max_overestimate_m": float(np.max(ours - ref, initial=0.0)),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.pairs < 1:
        ap.error("--pairs must be >= 1")
    rng = np.random.default_rng(args.seed)
    rows = []
    for name, mesh in audit_meshes().items():
        A, B = random_pairs(mesh, args.pairs, rng)
        compiled_distances(mesh, A[:2], B[:2])  # compile / load the kernels first
        t0 = time.perf_counter()
        ours = compiled_distances(mesh, A, B)
        t1 = time.perf_counter()
        ref = fcl_distances(mesh, A, B)
        t2 = time.perf_counter()
        row = {"mesh": name, "triangles": len(mesh.faces), "closed": bool(mesh.is_watertight),
               **compare(ours, ref), "compiled_s": round(t1 - t0, 4), "fcl_s": round(t2 - t1, 4),
               "load1": round(os.getloadavg()[0], 2)}
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    ok = all(r["max_diff_beyond_band_m"] <= CONTACT_BAND_M and r["max_overestimate_m"]
             <= CONTACT_BAND_M for r in rows)
    if args.out is not None:
        write_csv(args.out, rows)
    print("PASS" if ok else "FAIL: a distance differs or is over-estimated beyond 1 um")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
