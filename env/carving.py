"""Space-carved link shapes (paper II-A.2): a stock block per link minus what its neighbours sweep.

Each link starts as a block ``[0, a_k] x [-w, w] x [-w, w]`` in its link frame. Each
neighbour's block is turned through the full range of the joint they share, and the swept
volume is subtracted (manifold3d booleans). The sweep is built from convex hulls of
consecutive poses of the neighbour block inflated by the arc's bulge, so it contains the
exact swept volume: carved neighbours can never intersect anywhere in their range, and at
the joint limits they touch up to that bulge (the arm folds up).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle.core.frames import apply_transform
from tentacle.env.links import LINK_NAMES, N_LINKS, relative_link_transform

log = logging.getLogger(__name__)

#: ABS, the paper's printing material (1.04 g/cm^3).
ABS_DENSITY_KG_M3 = 1040.0
DEFAULT_HALF_WIDTH_M = 0.008
DEFAULT_STEP_DEG = 5.0


@dataclass(frozen=True)
class CarvedLink:
    """One carved link in its link frame.

    Attributes
    ----------
    name : str, ``l0`` .. ``l6``
    vertices : (V, 3) float, metres
    faces : (F, 3) int
    volume_m3 : float
    mass_kg : float, at the density the links were carved with
    stock_volume_m3 : float, the block before carving
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    volume_m3: float
    mass_kg: float
    stock_volume_m3: float


@dataclass(frozen=True)
class CarvedLinks:
    """The 7 carved links and how they were made.

    Attributes
    ----------
    links : tuple of 7 CarvedLink
    half_width_m : float, half the side of each stock block's square section
    step_deg : float, largest angle between consecutive poses of a sweep
    density_kg_m3 : float
    files : tuple of str, the STL files written (empty when none were), and the cover
    covers : tuple of 7 ``env.cover.LinkCover`` or (), the capsule covers (``cover=True``)
    """

    links: tuple
    half_width_m: float
    step_deg: float
    density_kg_m3: float
    files: tuple = ()
    covers: tuple = ()

    @property
    def total_mass_kg(self) -> float:
        return float(sum(link.mass_kg for link in self.links))


def _manifold_box(lo, hi):
    import manifold3d

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return manifold3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def _swept(arm, k: int, n: int, lo, hi, step_deg: float):
    """Manifold containing every pose of neighbour ``n``'s block over the shared joint's range."""
    import manifold3d

    joint = max(k, n) - 1  # 0-based index of the shared joint
    m = arm.limits[joint]
    steps = max(1, int(math.ceil(2.0 * m / math.radians(step_deg))))
    thetas = np.linspace(-m, m, steps + 1)
    dtheta = thetas[1] - thetas[0]
    corners = _box_corners(lo, hi)
    # Farthest point of the block from the joint (the joint sits at the origin of the
    # distal link's frame): bounds the bulge of every arc.
    T0 = relative_link_transform(arm, k, n, 0.0)
    joint_in_k = T0[:3, 3] if n > k else np.zeros(3)
    pts0 = apply_transform(T0, corners)
    rmax = float(np.max(np.linalg.norm(pts0 - joint_in_k, axis=1)))
    bulge = rmax * (1.0 - math.cos(0.5 * dtheta)) + 1e-7
    fat = _box_corners(np.asarray(lo) - bulge, np.asarray(hi) + bulge)
    poses = [relative_link_transform(arm, k, n, th) for th in thetas]
    placed = [apply_transform(T, fat) for T in poses]
    hulls = [manifold3d.Manifold.hull_points(np.vstack([placed[i], placed[i + 1]]))
             for i in range(steps)]
    return manifold3d.Manifold.batch_boolean(hulls, manifold3d.OpType.Add)


def carve_links(arm, half_width_m: float = DEFAULT_HALF_WIDTH_M,
                step_deg: float = DEFAULT_STEP_DEG, out_dir=None,
                density_kg_m3: float = ABS_DENSITY_KG_M3, cover: bool | None = None
                ) -> CarvedLinks:
    """Carve the 7 links of ``arm`` and optionally write ``l0.stl`` .. ``l6.stl``.

    Parameters
    ----------
    arm : ik.Arm
    half_width_m : float, metres
        Half side of each stock block's square cross-section (8 mm: the default capsule).
    step_deg : float, degrees
        Largest angle between consecutive sweep poses; smaller carves closer to the exact
        swept volume (the carved surface sits at most the arc bulge outside it).
    out_dir : path, optional
        Folder to write the STL files into (created if needed).
    density_kg_m3 : float
        Material density for the reported masses; ABS by default.
    cover : bool or None
        Cover each link with capsules (``env.cover``; a few seconds a link), written as
        ``cover.json`` beside the STLs with their hashes. None: when ``out_dir`` is given.

    Returns
    -------
    CarvedLinks
    """
    import manifold3d  # noqa: F401  (fail early with a clear ImportError)

    w = float(half_width_m)
    if not (w > 0.0 and math.isfinite(w)):
        raise ValueError(f"half_width_m must be positive, got {half_width_m!r}")
    if not (0.0 < step_deg <= 45.0):
        raise ValueError(f"step_deg must lie in (0, 45] degrees, got {step_deg!r}")
    a = arm.lengths
    stock = [((0.0, -w, -w), (a[k], w, w)) for k in range(N_LINKS)]
    links = []
    for k in range(N_LINKS):
        body = _manifold_box(*stock[k])
        stock_volume = float(body.volume())
        for n in (k - 1, k + 1):
            if 0 <= n < N_LINKS:
                body = body - _swept(arm, k, n, *stock[n], step_deg)
        mesh = body.to_mesh()
        v = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
        f = np.asarray(mesh.tri_verts, dtype=np.int64)
        vol = float(body.volume())
        if len(f) == 0 or vol <= 0.0:
            raise ValueError(f"link {LINK_NAMES[k]} is carved away entirely; use thinner "
                             f"stock (half_width_m={w}) or shorter limits")
        links.append(CarvedLink(LINK_NAMES[k], v, f, vol, vol * density_kg_m3, stock_volume))
        log.info("carved %s: %.2f cm^3 of %.2f cm^3 stock, %.1f g", LINK_NAMES[k],
                 vol * 1e6, stock_volume * 1e6, vol * density_kg_m3 * 1e3)
    carved = CarvedLinks(tuple(links), w, float(step_deg), float(density_kg_m3))
    if cover or (cover is None and out_dir is not None):
        carved = dataclasses.replace(carved, covers=cover_links(carved.links))
    if out_dir is not None:
        carved = dataclasses.replace(carved, files=tuple(write_carved_links(
            carved.links, out_dir, carved.covers)))
    return carved


def cover_links(links) -> tuple:
    """The capsule cover of each carved link (``env.cover.cover_link``)."""
    from tentacle.env.cover import cover_link

    return tuple(cover_link(link.vertices, link.faces, link.name) for link in links)


def write_carved_links(links, out_dir, covers=()) -> list[str]:
    """Write one binary STL per link (``l0.stl`` ...) into ``out_dir``, and ``cover.json``
    when ``covers`` are given (with each STL's SHA-256); returns the paths."""
    import trimesh

    from tentacle.env.cover import file_sha256, write_cover

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for link in links:
        p = out / f"{link.name}.stl"
        trimesh.Trimesh(link.vertices, link.faces, process=False).export(str(p))
        paths.append(str(p))
    if covers:
        covers = [dataclasses.replace(c, stl_sha256=file_sha256(p)) for c, p in zip(covers, paths)]
        paths.append(write_cover(covers, out))
    return paths


def load_carved_cover(folder, meshes=None) -> tuple:
    """The covers of ``folder``'s links: its ``cover.json`` checked against the STLs
    (``SceneError`` when it does not match), or, when the folder has none (carved before
    covers existed), covers built now from ``meshes`` (``load_carved_links``' pairs)."""
    from tentacle.env.cover import COVER_FILE, cover_link, load_cover

    folder = Path(folder)
    if (folder / COVER_FILE).exists():
        return load_cover(folder, LINK_NAMES)
    log.warning("%s has no %s: covering the carved links now (tentacle carve writes it)",
                folder, COVER_FILE)
    meshes = load_carved_links(folder) if meshes is None else meshes
    return tuple(cover_link(v, f, name) for name, (v, f) in zip(LINK_NAMES, meshes))


def load_carved_links(folder) -> list[tuple[np.ndarray, np.ndarray]]:
    """Read ``l0.stl`` .. ``l6.stl`` from ``folder`` as (vertices, faces) pairs, link frames."""
    from tentacle.env.errors import SceneError
    from tentacle.env.scene import load_mesh_file

    folder = Path(folder)
    out = []
    for name in LINK_NAMES:
        try:
            out.append(load_mesh_file(folder / f"{name}.stl"))
        except SceneError as exc:
            raise SceneError(f"carved links in {folder}: {exc}") from exc
    return out


#: Sources whose code decides the carved links and their covers: the on-disk cache of
#: :func:`cached_carved_links` is keyed on them (an edit of either carves again).
_CARVE_SOURCES = ("carving.py", "cover.py", "links.py")


def _disk_cache_file(arm, half_width_m: float, step_deg: float) -> Path | None:
    """Where the default carved links of ``arm`` are kept between processes (beside numba's
    cache of this module), keyed on the arm, the carving settings and the sources."""
    import hashlib

    from tentacle.core import jitcache

    folder = jitcache.cache_dir_of(__file__)
    if folder is None:
        return None
    h = hashlib.sha256(repr((tuple(map(float, arm.lengths)), tuple(map(float, arm.limits)),
                             half_width_m, step_deg)).encode())
    for name in _CARVE_SOURCES:
        h.update(Path(__file__).with_name(name).read_bytes())
    return folder / f"carved-{h.hexdigest()[:20]}.pickle"


@functools.lru_cache(maxsize=8)
def cached_carved_links(arm, half_width_m: float, step_deg: float) -> CarvedLinks:
    """Carved and covered once per machine (on disk) and once per process (in memory):
    carving and covering take about 15 s."""
    import os
    import pickle

    path = _disk_cache_file(arm, half_width_m, step_deg)
    if path is not None and path.is_file():
        try:
            with open(path, "rb") as fh:
                carved = pickle.load(fh)
            if isinstance(carved, CarvedLinks) and len(carved.covers) == N_LINKS:
                return carved
        except Exception as exc:  # a torn or foreign file: carve again and replace it
            log.warning("ignoring the carved-link cache %s (%s)", path, exc)
    log.info("carving and covering the links (about 15 s, once; cached in %s)", path)
    carved = carve_links(arm, half_width_m, step_deg, cover=True)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            with open(tmp, "wb") as fh:
                pickle.dump(carved, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError as exc:
            log.warning("could not cache the carved links in %s (%s)", path, exc)
    return carved


def default_carved_meshes(arm, half_width_m: float = DEFAULT_HALF_WIDTH_M,
                          step_deg: float = DEFAULT_STEP_DEG) -> tuple:
    """Carved link meshes for ``arm`` with the defaults, carved once per process."""
    carved = cached_carved_links(arm, float(half_width_m), float(step_deg))
    return tuple((link.vertices, link.faces) for link in carved.links)


def default_carved_cover(arm, half_width_m: float = DEFAULT_HALF_WIDTH_M,
                         step_deg: float = DEFAULT_STEP_DEG) -> tuple:
    """The capsule covers of :func:`default_carved_meshes` (built with them, once)."""
    return cached_carved_links(arm, float(half_width_m), float(step_deg)).covers


#: Covers built from in-memory meshes this process, by the meshes' content hash.
_COVERS: dict = {}


def cover_of_meshes(pairs) -> tuple:
    """Covers of 7 link meshes given in memory (``(vertices, faces)`` pairs), built once per
    distinct set of meshes in a process."""
    import hashlib

    from tentacle.env.cover import cover_link

    h = hashlib.sha256()
    for v, f in pairs:
        h.update(np.ascontiguousarray(v, float).tobytes())
        h.update(np.ascontiguousarray(f, np.int64).tobytes())
    key = h.hexdigest()
    if key not in _COVERS:
        _COVERS[key] = tuple(cover_link(v, f, name) for name, (v, f) in zip(LINK_NAMES, pairs))
    return _COVERS[key]
