"""Capsule covers of the carved links (paper II-A.2): what the compiled checker certifies on.

Each carved link (a closed polytope, link frame) gets a set of capsules whose union contains
it and sticks out of it by at most ``DESIGN_EXCESS_M``. Every capsule's axis lies inside the
link at distance ``t`` or more from its surface and has radius ``t + DESIGN_EXCESS_M``, so no
point of the capsule is farther than that from the link (the ball of radius ``t`` about each
axis point is inside it). Containment is proven, not sampled: an octree of cubes over the
link's box ends in cubes that lie either wholly inside one capsule (all 8 corners: capsules
are convex) or wholly outside the link (centre outside, surface farther than the half
diagonal); a cube that is neither at ``MIN_CELL_M`` makes the construction fail. The excess
is also measured (samples of every capsule's surface, their distance to the link).

A cover is stored beside the STLs as ``cover.json`` (``COVER_SCHEMA``) with the SHA-256 of the
STL file each link's capsules cover; :func:`load_cover` refuses one that does not match.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

log = logging.getLogger(__name__)

COVER_SCHEMA = "tentacle.cover/1"
COVER_FILE = "cover.json"
#: Largest distance of a cover point from its link, by construction (the issue allows 1 mm).
DESIGN_EXCESS_M = 0.0008
#: Every target sample lies this far inside a chosen capsule: the proof's cubes then fit.
COVER_MARGIN_M = 0.0001
#: Spacing of the candidate capsule axes (y, z) and of the depth samples along them (x).
AXIS_GRID_M = 0.001
DEPTH_STEP_M = 0.0005
#: Axis depths (metres from the surface) the candidates are cut at.
#: (just below the grid's own depths: a sample half a step from a face is kept at 0.5 mm).
DEPTH_LEVELS_M = tuple(max(t - 0.00005, 0.00002) for t in (
    0.0, 0.0005, 0.001, 0.0015, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.010, 0.012,
    0.015))
#: Spacing of the surface samples the greedy choice covers.
SURFACE_STEP_M = 0.001
#: Starting and smallest half side of the containment proof's cubes.
START_CELL_M = 0.001
MIN_CELL_M = 0.000005
#: Most cubes a level of the proof may hold (beyond, the cover is refined first).
MAX_CELLS = 400_000
#: Greedy rounds (a round adds the proof's uncovered cubes as targets).
MAX_ROUNDS = 8


@dataclass(frozen=True)
class LinkCover:
    """The capsules covering one link, link frame.

    Attributes
    ----------
    name : str, ``l0`` .. ``l6``
    segments : (E, 2, 3) float, metres, each capsule's axis ends
    radii : (E,) float, metres
    excess_m : float, metres, the largest measured distance of a cover surface sample from the
        link (at most ``DESIGN_EXCESS_M`` by construction)
    stl_sha256 : str, SHA-256 of the STL file covered ("" for a link never written)
    """

    name: str
    segments: np.ndarray
    radii: np.ndarray
    excess_m: float
    stl_sha256: str = ""

    def to_dict(self) -> dict:
        elems = np.concatenate([self.segments.reshape(-1, 6), self.radii[:, None]], axis=1)
        return {"name": self.name, "stl_sha256": self.stl_sha256, "excess_m": self.excess_m,
                "capsules": elems.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "LinkCover":
        e = np.asarray(d["capsules"], dtype=float).reshape(-1, 7)
        if len(e) == 0 or not np.all(np.isfinite(e)) or np.any(e[:, 6] <= 0.0):
            raise ValueError(f"link {d.get('name')!r}: capsules must be finite, positive radii")
        return cls(str(d["name"]), e[:, :6].reshape(-1, 2, 3).copy(), e[:, 6].copy(),
                   float(d["excess_m"]), str(d["stl_sha256"]))


# -- distances to the link (compiled mesh narrow phase) -------------------------------------
class _Solid:
    """A closed link mesh's BVH: signed depth of points (positive inside)."""

    def __init__(self, vertices, faces):
        from tentacle.env.meshphase import build_mesh_tree

        v = np.asarray(vertices, float)
        self.tri_f, self.nf, self.ni = build_mesh_tree(v[np.asarray(faces, np.int64)])

    def seg_dist(self, A, B) -> np.ndarray:
        from tentacle.env.meshphase import seg_mesh_dist_many

        out = np.empty(len(A))
        seg_mesh_dist_many(np.ascontiguousarray(A, float), np.ascontiguousarray(B, float), 0,
                           self.tri_f, self.nf, self.ni, out)
        return out

    def inside(self, P) -> np.ndarray:
        from tentacle.env.meshphase import points_inside_many

        out = np.empty(len(P), dtype=bool)
        points_inside_many(np.ascontiguousarray(P, float), 0, self.tri_f, self.nf, self.ni, out)
        return out

    def depth(self, P) -> np.ndarray:
        """(N,) signed distance to the surface, metres: positive inside."""
        d = self.seg_dist(P, P)
        return np.where(self.inside(P), d, -d)


def seg_point_distances(P0, P1, X) -> np.ndarray:
    """(E, N) distances of points X (N, 3) to segments P0-P1 (E, 3)."""
    d = P1 - P0
    dd = np.einsum("ij,ij->i", d, d)
    rel = X[None, :, :] - P0[:, None, :]
    t = np.einsum("enj,ej->en", rel, d) / np.where(dd > 0.0, dd, 1.0)[:, None]
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d[:, None, :], axis=2)


@numba.njit(cache=True)
def _within(A, B, R, X, out):
    """out[n, e] = point X[n] lies within R[e] of segment A[e]-B[e] (the compiled body of
    ``seg_point_distances(A, B, X).T <= R``, tested against it)."""
    for n in range(X.shape[0]):
        for e in range(A.shape[0]):
            dx, dy, dz = B[e, 0] - A[e, 0], B[e, 1] - A[e, 1], B[e, 2] - A[e, 2]
            dd = dx * dx + dy * dy + dz * dz
            px, py, pz = X[n, 0] - A[e, 0], X[n, 1] - A[e, 1], X[n, 2] - A[e, 2]
            t = 0.0
            if dd > 0.0:
                t = min(max((px * dx + py * dy + pz * dz) / dd, 0.0), 1.0)
            ex, ey, ez = px - t * dx, py - t * dy, pz - t * dz
            out[n, e] = ex * ex + ey * ey + ez * ez <= R[e] * R[e]


def within(A, B, R, X) -> np.ndarray:
    """(E, N) bool: point X[n] inside capsule A[e]-B[e] of radius R[e] (a view of an (N, E)
    array: ``.T`` is contiguous)."""
    out = np.empty((len(X), len(A)), dtype=np.bool_)
    _within(np.ascontiguousarray(A, float), np.ascontiguousarray(B, float),
            np.ascontiguousarray(R, float), np.ascontiguousarray(X, float), out)
    return out.T


# -- construction ----------------------------------------------------------------------------
def _grid(lo, hi, step):
    n = max(1, int(math.ceil((hi - lo) / step)))
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


def _candidates_along(solid: _Solid, lo, hi, excess_m, axis: int):
    """Capsules along link axis ``axis``: on each line of a grid across it, each run of depth
    samples at or above a level becomes an axis; its exact clearance t gives radius
    t + excess."""
    a, b = [i for i in range(3) if i != axis]
    xs = np.arange(lo[axis], hi[axis] + DEPTH_STEP_M, DEPTH_STEP_M)
    U, V = np.meshgrid(_grid(lo[a], hi[a], AXIS_GRID_M), _grid(lo[b], hi[b], AXIS_GRID_M),
                       indexing="ij")
    lines = np.stack([U.ravel(), V.ravel()], axis=1)
    P = np.empty((len(lines), len(xs), 3))
    P[:, :, axis] = xs[None, :]
    P[:, :, a] = lines[:, :1]
    P[:, :, b] = lines[:, 1:]
    depth = solid.depth(P.reshape(-1, 3)).reshape(len(lines), len(xs))
    A, B = [], []
    for li in range(len(lines)):
        for t in DEPTH_LEVELS_M:
            ok = depth[li] >= t
            if not ok.any():
                break
            edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.view(np.int8), [0]])))
            for i0, i1 in edges.reshape(-1, 2):
                A.append(P[li, i0])
                B.append(P[li, i1 - 1])
    return A, B


def _candidates(solid: _Solid, lo, hi, excess_m):
    """Candidate capsules along the link's x, y and z axes (the carved faces and edges run
    along them: the stock block's and the sweeps', which are prisms along joint axes)."""
    A, B = [], []
    for axis in range(3):
        a, b = _candidates_along(solid, lo, hi, excess_m, axis)
        A += a
        B += b
    A, B = np.asarray(A, float), np.asarray(B, float)
    t = solid.seg_dist(A, B)
    keep = solid.inside(A) & (t > 0.0)
    A, B, t = A[keep], B[keep], t[keep]
    return A, B, t + excess_m


def _surface_samples(vertices, faces, step) -> np.ndarray:
    """Vertices, and per triangle a barycentric grid no coarser than ``step``."""
    v = np.asarray(vertices, float)
    out = [v]
    for tri in v[np.asarray(faces)]:
        n = max(1, int(math.ceil(max(np.linalg.norm(tri[1] - tri[0]),
                                     np.linalg.norm(tri[2] - tri[1]),
                                     np.linalg.norm(tri[0] - tri[2])) / step)))
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        m = i + j <= n
        a, b = i[m] / n, j[m] / n
        out.append(tri[0] + a[:, None] * (tri[1] - tri[0]) + b[:, None] * (tri[2] - tri[0]))
    return np.concatenate(out)


def _greedy(covers: np.ndarray, chosen: list) -> list:
    """Add candidates until every sample is covered, most newly covered samples first.
    ``covers`` (S, C) bool: sample s lies in candidate c (one row per sample: the counts
    update reads whole rows)."""
    left = ~covers[:, chosen].any(axis=1) if chosen else np.ones(covers.shape[0], bool)
    if np.any(left & ~covers.any(axis=1)):
        raise ValueError("a sample lies in no candidate capsule (candidate grid too coarse)")
    counts = covers[left].sum(axis=0)
    while left.any():
        e = int(np.argmax(counts))
        chosen.append(e)
        new = covers[:, e] & left
        counts -= covers[new].sum(axis=0)
        left &= ~new
    return chosen


def _inside_capsules(P, A, B, R) -> np.ndarray:
    """(E, N) bool: point n inside capsule e."""
    return within(A, B, R, P)


_CORNERS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)


def prove_contained(solid: _Solid, lo, hi, A, B, R) -> np.ndarray:
    """Points of the link no capsule contains, found on the way (none: every point of the
    link lies in a capsule, proven). Cubes start at half side ``START_CELL_M`` and split
    while they straddle capsules; the centre of a cube inside the link and in no capsule is
    such a point, and so is every cube still unsettled at ``MIN_CELL_M`` (or beyond
    ``MAX_CELLS``: a few of them are returned)."""
    h = START_CELL_M
    C = np.stack(np.meshgrid(*[np.arange(lo[i] + h, hi[i] + h, 2 * h) for i in range(3)],
                             indexing="ij"), axis=-1).reshape(-1, 3)
    while len(C):
        half_diag = h * math.sqrt(3.0)
        depth = solid.depth(C)
        keep = depth >= -half_diag * (1.0 + 1e-9)
        C, depth = C[keep], depth[keep]
        settled = np.zeros(len(C), bool)
        missed = np.zeros(len(C), bool)
        for c0 in range(0, len(C), 4096):
            cc = C[c0:c0 + 4096]
            corners = (cc[:, None, :] + h * _CORNERS[None]).reshape(-1, 3)
            ins = _inside_capsules(corners, A, B, R).reshape(len(A), len(cc), 8).all(axis=2)
            settled[c0:c0 + 4096] = ins.any(axis=0)
            missed[c0:c0 + 4096] = ~_inside_capsules(cc, A, B, R).any(axis=0)
        missed &= depth > 0.0
        if missed.any():
            return C[missed]
        C = C[~settled]
        if h <= MIN_CELL_M or len(C) > MAX_CELLS:
            return C[:: max(1, len(C) // 1000)]
        h *= 0.5
        C = (C[:, None, :] + h * _CORNERS[None]).reshape(-1, 3)
    return np.zeros((0, 3))


def capsule_surface_samples(A, B, R, n_ring: int = 24, n_axis: int = 8) -> np.ndarray:
    """Points on the surfaces of capsules A-B (E, 3) radius R (E,): rings along the axis
    and hemispheres at both ends."""
    out = []
    phi = np.linspace(0.0, 2 * np.pi, n_ring, endpoint=False)
    for a, b, r in zip(A, B, R):
        d = b - a
        L = np.linalg.norm(d)
        u = d / L if L > 0 else np.array([1.0, 0.0, 0.0])
        v = np.cross(u, [0.0, 0.0, 1.0] if abs(u[2]) < 0.9 else [1.0, 0.0, 0.0])
        v /= np.linalg.norm(v)
        w = np.cross(u, v)
        ring = np.cos(phi)[:, None] * v + np.sin(phi)[:, None] * w
        for s in np.linspace(0.0, 1.0, n_axis):
            out.append(a + s * d + r * ring)
        for theta in np.linspace(0.0, 0.5 * np.pi, 7)[1:]:
            rr = r * np.cos(theta) * ring
            out.append(b + r * np.sin(theta) * u + rr)
            out.append(a - r * np.sin(theta) * u + rr)
    return np.concatenate(out)


def measured_excess(solid: _Solid, A, B, R) -> float:
    """Largest distance (m) of the capsules' surface samples from the link (0 inside)."""
    P = capsule_surface_samples(A, B, R)
    return float(max(np.max(-solid.depth(P)), 0.0))


def cover_link(vertices, faces, name: str = "", excess_m: float = DESIGN_EXCESS_M,
               stl_sha256: str = "") -> LinkCover:
    """Cover one closed link mesh (link frame, metres) with capsules (module docstring).

    Raises ValueError when the proof fails (a part of the link no capsule contains).
    """
    v = np.asarray(vertices, float)
    solid = _Solid(v, faces)
    lo, hi = v.min(axis=0), v.max(axis=0)
    A, B, R = _candidates(solid, lo, hi, excess_m)
    # targets: the surface, and the depth grid's inside points (the proof decides the rest)
    targets = _surface_samples(v, faces, SURFACE_STEP_M)
    chosen: list = []
    for _ in range(MAX_ROUNDS):
        covers = within(A, B, R - COVER_MARGIN_M, targets).T  # (S, C), contiguous
        chosen = _greedy(covers, chosen)
        left = prove_contained(solid, lo, hi, A[chosen], B[chosen], R[chosen])
        if len(left) == 0:
            break
        log.info("cover %s: %d cubes unproven, adding them as targets", name, len(left))
        targets = np.concatenate([targets, left])
    else:
        raise ValueError(f"link {name}: the capsule cover could not be proven to contain it")
    A, B, R = A[chosen], B[chosen], R[chosen]
    excess = measured_excess(solid, A, B, R)
    log.info("cover %s: %d capsules, measured excess %.3f mm", name, len(R), excess * 1e3)
    return LinkCover(name, np.stack([A, B], axis=1), R.copy(), excess, stl_sha256)


# -- files -----------------------------------------------------------------------------------
def file_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_cover(covers, folder) -> str:
    """Write ``cover.json`` for ``covers`` (7 LinkCover) into ``folder``; returns its path."""
    p = Path(folder) / COVER_FILE
    p.write_text(json.dumps({"schema": COVER_SCHEMA, "design_excess_m": DESIGN_EXCESS_M,
                             "links": [c.to_dict() for c in covers]}))
    return str(p)


def load_cover(folder, names) -> tuple:
    """The covers of ``names`` (``l0`` ..) from ``folder``/cover.json, each checked against
    the SHA-256 of ``folder``/NAME.stl; ``SceneError`` naming the file and the problem for a
    cover that is unreadable or does not match its STL."""
    from tentacle.env.errors import SceneError

    p = Path(folder) / COVER_FILE
    try:
        doc = json.loads(p.read_text())
        if doc.get("schema") != COVER_SCHEMA:
            raise ValueError(f"schema is {doc.get('schema')!r}, expected {COVER_SCHEMA!r}")
        by_name = {d["name"]: LinkCover.from_dict(d) for d in doc["links"]}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SceneError(f"{p}: not a carved-link cover ({exc})") from None
    out = []
    for name in names:
        if name not in by_name:
            raise SceneError(f"{p}: no cover for link {name}")
        stl = Path(folder) / f"{name}.stl"
        if by_name[name].stl_sha256 != file_sha256(stl):
            raise SceneError(f"{p}: the cover of {name} does not match {stl} (SHA-256 differs; "
                             f"re-run tentacle carve)")
        out.append(by_name[name])
    return tuple(out)
