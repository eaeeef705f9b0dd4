"""Inspection scenes: the arm's base pose, its start, obstacles and inspection targets.

A scene round-trips through a YAML file of a fixed schema (issue 3, section 1). Every
length is in metres, every angle in radians, rpy is URDF's ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
Loading is strict: errors name the file, the object and the field; nothing in a scene file
is executed (``yaml.safe_load``).
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Union

import numpy as np
import yaml

from tentacle.env.errors import SceneError
from tentacle.env.geometry import rotation_from_rpy, transform_from_pose
from tentacle.env.tolerances import MIN_DIRECTION_NORM, MIN_MESH_AREA_M2

log = logging.getLogger(__name__)

#: libyaml's safe loader where PyYAML was built with it (8x faster on a scene file than the
#: pure-Python one, same results), else the pure-Python safe loader.
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_ZERO3 = (0.0, 0.0, 0.0)


def _t3(x) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.asarray(x, dtype=float).reshape(3))


@dataclass(frozen=True)
class _Placed:
    """Common fields: a unique name and the pose of the object's frame in the world."""

    name: str
    position: tuple[float, float, float] = _ZERO3
    rpy: tuple[float, float, float] = _ZERO3

    def __post_init__(self):
        object.__setattr__(self, "position", _t3(self.position))
        object.__setattr__(self, "rpy", _t3(self.rpy))
        if hasattr(self, "size"):
            object.__setattr__(self, "size", _t3(self.size))
        for attr in ("radius", "length", "scale"):
            if hasattr(self, attr):
                object.__setattr__(self, attr, float(getattr(self, attr)))

    @property
    def T_world_object(self) -> np.ndarray:
        """(4, 4) float: pose of the object frame in the world."""
        return transform_from_pose(self.position, self.rpy)


@dataclass(frozen=True)
class Box(_Placed):
    """A box centred on its frame. ``size``: (3,) full extents, metres."""

    size: tuple[float, float, float] = (0.1, 0.1, 0.1)
    type = "box"

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre (3,) and half extents (3,) of the object's box in its own frame."""
        return np.zeros(3), 0.5 * np.asarray(self.size)


@dataclass(frozen=True)
class Cylinder(_Placed):
    """A cylinder centred on its frame, axis along local z. ``radius``, ``length`` in metres."""

    radius: float = 0.01
    length: float = 0.1
    type = "cylinder"

    def local_bounds(self):
        r, h = self.radius, 0.5 * self.length
        return np.zeros(3), np.array([r, r, h])


@dataclass(frozen=True)
class Sphere(_Placed):
    """A sphere centred on its frame. ``radius`` in metres (rpy is ignored and not saved)."""

    radius: float = 0.01
    type = "sphere"

    def local_bounds(self):
        return np.zeros(3), np.full(3, self.radius)


@dataclass(frozen=True)
class Capsule(_Placed):
    """A capsule centred on its frame, axis along local z; ``length`` excludes the caps."""

    radius: float = 0.01
    length: float = 0.1
    type = "capsule"

    def local_bounds(self):
        r = self.radius
        return np.zeros(3), np.array([r, r, 0.5 * self.length + r])


@dataclass(frozen=True)
class Mesh(_Placed):
    """A triangle mesh loaded through trimesh, scaled uniformly, in its own frame.

    Attributes
    ----------
    file : str
        The path as written in the scene (relative to the YAML file's folder).
    scale : float
        Uniform scale applied to the file's vertices (e.g. 0.001 for millimetre STLs).
    vertices : (V, 3) float, metres, scaled, object frame
    faces : (F, 3) int
    source : str
        Absolute path the mesh was read from (used to write ``file`` relative to a new YAML);
        two meshes compare equal when their source, scale and pose are.
    """

    file: str = field(default="", compare=False)
    scale: float = 1.0
    vertices: np.ndarray = field(default=None, compare=False, repr=False)
    faces: np.ndarray = field(default=None, compare=False, repr=False)
    source: str = field(default="", repr=False)
    type = "mesh"

    def local_bounds(self):
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return 0.5 * (lo + hi), 0.5 * (hi - lo)


SceneObject = Union[Box, Cylinder, Sphere, Capsule, Mesh]


@dataclass(frozen=True)
class Target:
    """An inspection pose in the world: tool-tip ``position`` (m) and unit ``direction``.

    ``witness`` (optional) certifies that the target can be planned to: a joint path
    (M, 6), radians, from the scene's start to a configuration that reaches the target at
    level 5, collision-free when re-checked densely (:mod:`env.witness`). None when the
    target is uncertified.
    """

    name: str
    position: tuple[float, float, float]
    direction: tuple[float, float, float]
    witness: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self):
        d = np.asarray(self.direction, dtype=float)
        n = float(np.linalg.norm(d))
        if not np.all(np.isfinite(d)) or n < MIN_DIRECTION_NORM:
            raise ValueError(f"target {self.name!r}: direction must be a finite non-zero 3-vector")
        object.__setattr__(self, "position", _t3(self.position))
        object.__setattr__(self, "direction", _t3(d / n))
        if self.witness is not None:
            W = np.asarray(self.witness, dtype=float)
            if W.ndim != 2 or W.shape[1] != 6 or len(W) == 0 or not np.all(np.isfinite(W)):
                raise ValueError(f"target {self.name!r}: witness must be a non-empty list of "
                                 f"6 finite joint angles per state, got shape {W.shape}")
            object.__setattr__(self, "witness", tuple(tuple(float(v) for v in q) for q in W))

    @property
    def witness_array(self) -> np.ndarray | None:
        """(M, 6) float, radians, or None."""
        return None if self.witness is None else np.array(self.witness)

    @property
    def position_array(self) -> np.ndarray:
        return np.array(self.position)

    @property
    def direction_array(self) -> np.ndarray:
        return np.array(self.direction)


@dataclass(frozen=True)
class Scene:
    """An inspection scene.

    Attributes
    ----------
    name : str
    base_position : (3,) float, metres: position of the arm base frame (joint 1) in the world
    base_rpy : (3,) float, radians: its orientation (URDF rpy)
    start : (6,) float, radians: the start configuration
    objects : tuple of Box, Cylinder, Sphere, Capsule, Mesh
    targets : tuple of Target, world frame
    """

    name: str
    base_position: tuple[float, float, float] = _ZERO3
    base_rpy: tuple[float, float, float] = _ZERO3
    start: tuple[float, ...] = (0.0,) * 6
    objects: tuple = ()
    targets: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "base_position", _t3(self.base_position))
        object.__setattr__(self, "base_rpy", _t3(self.base_rpy))
        start = np.asarray(self.start, dtype=float)
        if start.shape != (6,) or not np.all(np.isfinite(start)):
            raise ValueError(f"start must be 6 finite angles, got {self.start!r}")
        object.__setattr__(self, "start", tuple(float(v) for v in start))
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "targets", tuple(self.targets))
        for kind, items in (("object", self.objects), ("target", self.targets)):
            names = [o.name for o in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"duplicate {kind} names: {dup}")

    # -- poses ---------------------------------------------------------------------------
    @property
    def T_world_base(self) -> np.ndarray:
        """(4, 4) float: pose of the arm base frame in the world."""
        return transform_from_pose(self.base_position, self.base_rpy)

    @property
    def start_array(self) -> np.ndarray:
        """(6,) float, radians."""
        return np.array(self.start)

    def target(self, name: str) -> Target:
        """The target called ``name`` (KeyError if there is none)."""
        for t in self.targets:
            if t.name == name:
                return t
        raise KeyError(f"scene {self.name!r} has no target {name!r}; it has "
                       f"{[t.name for t in self.targets]}")

    def object(self, name: str):
        """The object called ``name`` (KeyError if there is none)."""
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"scene {self.name!r} has no object {name!r}")

    def target_in_base(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Target ``name`` in the base frame: ``p_base = R^T (p_world - t)``, ``d_base = R^T d``."""
        t = self.target(name)
        T = self.T_world_base
        R, p0 = T[:3, :3], T[:3, 3]
        return R.T @ (t.position_array - p0), R.T @ t.direction_array

    # -- files ---------------------------------------------------------------------------
    @classmethod
    def load(cls, path) -> "Scene":
        """Read a scene YAML file (meshes relative to its folder) and validate its form.
        Raises SceneError.

        Loading reads data only: targets' witness paths are certified by an explicit
        ``env.check_witnesses(scene, checker)`` with the checker (and so the arm) the
        caller uses.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise SceneError(f"{path}: cannot read scene file: {exc.strerror or exc}") from exc
        try:
            data = yaml.load(text, Loader=_YAML_LOADER)
        except yaml.YAMLError as exc:
            raise SceneError(f"{path}: malformed YAML: {exc}") from exc
        return cls.from_dict(data, source=str(path), base_dir=path.parent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>", base_dir=".") -> "Scene":
        """Build a scene from the parsed YAML mapping. Raises SceneError naming the field."""
        return _parse_scene(data, source, Path(base_dir))

    def to_dict(self, base_dir=None) -> dict:
        """The YAML mapping; mesh ``file`` paths are made relative to ``base_dir`` if given."""
        out: dict[str, Any] = {
            "name": self.name,
            "base": {"position": list(self.base_position), "rpy": list(self.base_rpy)},
            "start": list(self.start),
            "objects": [_object_to_dict(o, base_dir) for o in self.objects],
            "targets": [_target_to_dict(t) for t in self.targets],
        }
        return out

    def save(self, path) -> None:
        """Write the scene as YAML; mesh paths are rewritten relative to the new folder."""
        path = Path(path)
        data = self.to_dict(base_dir=path.parent)
        path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
        log.info("wrote scene %s to %s", self.name, path)

    def replace(self, **changes) -> "Scene":
        """A copy with some fields changed (``dataclasses.replace``).

        A witness path holds only for its scene's start, base and objects: when one of those
        changes (and the targets are not given anew) the targets lose their witnesses.
        """
        moved = any(k in changes and changes[k] != getattr(self, k)
                    for k in ("start", "base_position", "base_rpy", "objects"))
        if moved and "targets" not in changes and any(t.witness for t in self.targets):
            changes["targets"] = tuple(replace(t, witness=None) for t in self.targets)
            log.info("scene %s changed: its targets' witness paths are dropped", self.name)
        return replace(self, **changes)


# ---------------------------------------------------------------------------------------
# Parsing
# ---------------------------------------------------------------------------------------

_OBJECT_FIELDS = {
    "box": {"name", "type", "size", "position", "rpy"},
    "cylinder": {"name", "type", "radius", "length", "position", "rpy"},
    "sphere": {"name", "type", "radius", "position", "rpy"},
    "capsule": {"name", "type", "radius", "length", "position", "rpy"},
    "mesh": {"name", "type", "file", "scale", "position", "rpy"},
}
_REQUIRED = {
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "mesh": ("file",),
}


class _Where:
    """Builds error messages that name the file, the object and the field."""

    def __init__(self, source: str, what: str = ""):
        self.source, self.what = source, what

    def err(self, field_name: str, msg: str) -> SceneError:
        what = f" {self.what}" if self.what else ""
        return SceneError(f"{self.source}:{what} field '{field_name}': {msg}")


def _number(value, where: _Where, name: str, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.err(name, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise where.err(name, f"must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise where.err(name, f"must be positive, got {v!r}")
    if nonneg and v < 0.0:
        raise where.err(name, f"must not be negative, got {v!r}")
    return v


def _vector(value, n: int, where: _Where, name: str, positive=False) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise where.err(name, f"must be a list of {n} numbers, got {value!r}")
    return tuple(_number(v, where, f"{name}[{i}]", positive=positive) for i, v in enumerate(value))


def _mapping(value, where: _Where, name: str) -> dict:
    if not isinstance(value, dict):
        raise where.err(name, f"must be a mapping, got {type(value).__name__}")
    return value


def _parse_scene(data, source: str, base_dir: Path) -> Scene:
    top = _Where(source)
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene file must be a YAML mapping, got "
                         f"{type(data).__name__}")
    unknown = set(data) - {"name", "base", "start", "objects", "targets"}
    if unknown:
        raise top.err(sorted(unknown)[0], "unknown top-level field")
    if "name" not in data:
        raise top.err("name", "missing")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise top.err("name", f"must be a non-empty string, got {name!r}")
    base = _mapping(data.get("base", {}), top, "base")
    unknown = set(base) - {"position", "rpy"}
    if unknown:
        raise top.err(f"base.{sorted(unknown)[0]}", "unknown field")
    base_position = _vector(base.get("position", [0, 0, 0]), 3, top, "base.position")
    base_rpy = _vector(base.get("rpy", [0, 0, 0]), 3, top, "base.rpy")
    start = data.get("start", [0.0] * 6)
    start = _vector(start, 6, top, "start") if start is not None else (0.0,) * 6

    raw_objects = data.get("objects", []) or []
    if not isinstance(raw_objects, list):
        raise top.err("objects", "must be a list")
    objects, seen = [], set()
    for i, raw in enumerate(raw_objects):
        obj = _parse_object(raw, i, source, base_dir)
        if obj.name in seen:
            raise _Where(source, f"objects[{i}] '{obj.name}':").err("name", "duplicate name")
        seen.add(obj.name)
        objects.append(obj)

    raw_targets = data.get("targets", []) or []
    if not isinstance(raw_targets, list):
        raise top.err("targets", "must be a list")
    targets, seen = [], set()
    for i, raw in enumerate(raw_targets):
        w = _Where(source, f"targets[{i}]:")
        raw = _mapping(raw, w, "targets")
        tname = raw.get("name")
        if not isinstance(tname, str) or not tname:
            raise w.err("name", f"must be a non-empty string, got {tname!r}")
        w = _Where(source, f"targets[{i}] '{tname}':")
        unknown = set(raw) - {"name", "position", "direction", "witness"}
        if unknown:
            raise w.err(sorted(unknown)[0], "unknown field")
        for req in ("position", "direction"):
            if req not in raw:
                raise w.err(req, "missing")
        pos = _vector(raw["position"], 3, w, "position")
        d = _vector(raw["direction"], 3, w, "direction")
        if float(np.linalg.norm(d)) < MIN_DIRECTION_NORM:
            raise w.err("direction", "must be non-zero")
        if tname in seen:
            raise w.err("name", "duplicate name")
        seen.add(tname)
        witness = _witness(raw["witness"], w) if raw.get("witness") is not None else None
        targets.append(Target(tname, pos, d, witness))
    return Scene(name=name, base_position=base_position, base_rpy=base_rpy, start=start,
                 objects=tuple(objects), targets=tuple(targets))


def _witness(value, where: _Where) -> tuple:
    if not isinstance(value, list) or not value:
        raise where.err("witness", f"must be a non-empty list of states, got {value!r}")
    return tuple(_vector(q, 6, where, f"witness[{k}]") for k, q in enumerate(value))


def _target_to_dict(t: Target) -> dict:
    d: dict[str, Any] = {"name": t.name, "position": list(t.position),
                         "direction": list(t.direction)}
    if t.witness is not None:
        d["witness"] = [list(q) for q in t.witness]
    return d


def _parse_object(raw, i: int, source: str, base_dir: Path):
    w = _Where(source, f"objects[{i}]:")
    raw = _mapping(raw, w, "objects")
    oname = raw.get("name")
    if not isinstance(oname, str) or not oname:
        raise w.err("name", f"must be a non-empty string, got {oname!r}")
    w = _Where(source, f"objects[{i}] '{oname}':")
    otype = raw.get("type")
    if otype not in _OBJECT_FIELDS:
        raise w.err("type", f"unknown type {otype!r}; expected one of {sorted(_OBJECT_FIELDS)}")
    unknown = set(raw) - _OBJECT_FIELDS[otype]
    if unknown:
        raise w.err(sorted(unknown)[0], f"unknown field for a {otype}")
    for req in _REQUIRED[otype]:
        if req not in raw:
            raise w.err(req, "missing")
    position = _vector(raw.get("position", [0, 0, 0]), 3, w, "position")
    rpy = _vector(raw.get("rpy", [0, 0, 0]), 3, w, "rpy")
    if otype == "box":
        size = _vector(raw["size"], 3, w, "size", positive=True)
        return Box(oname, position, rpy, size=size)
    if otype == "sphere":
        return Sphere(oname, position, rpy, radius=_number(raw["radius"], w, "radius", positive=True))
    if otype in ("cylinder", "capsule"):
        cls = Cylinder if otype == "cylinder" else Capsule
        r = _number(raw["radius"], w, "radius", positive=True)
        length = _number(raw["length"], w, "length", positive=(otype == "cylinder"),
                         nonneg=True)
        return cls(oname, position, rpy, radius=r, length=length)
    # mesh
    file = raw["file"]
    if not isinstance(file, str) or not file:
        raise w.err("file", f"must be a non-empty path string, got {file!r}")
    scale = _number(raw.get("scale", 1.0), w, "scale", positive=True)
    full = (base_dir / file).resolve()
    vertices, faces = load_mesh_file(full, w)
    return Mesh(oname, position, rpy, file=file, scale=scale, vertices=vertices * scale,
                faces=faces, source=str(full))


def load_mesh_file(path: Path, where: _Where | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh (STL, OBJ, PLY, GLB, ...) through trimesh and validate it.

    Returns
    -------
    vertices : (V, 3) float, file units
    faces : (F, 3) int
    """
    import trimesh  # heavy; only meshes need it

    where = where or _Where(str(path))
    if not path.is_file():
        raise where.err("file", f"mesh file not found: {path}")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise where.err("file", f"cannot read mesh {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise where.err("file", f"no triangle mesh in {path}")
    from tentacle.env.meshphase import validate_mesh  # h1-mesh: one line per bad mesh

    try:  # before processing, which silently drops NaN vertices and their faces
        validate_mesh(path, np.asarray(mesh.vertices, float), np.asarray(mesh.faces))
    except SceneError as exc:
        raise where.err("file", str(exc)) from None
    mesh.process()
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0 or len(vertices) < 3:
        raise where.err("file", f"degenerate mesh (no triangles) in {path}")
    if not np.all(np.isfinite(vertices)):
        raise where.err("file", f"mesh {path} has non-finite vertices")
    if float(mesh.area) <= MIN_MESH_AREA_M2:
        raise where.err("file", f"degenerate mesh (zero area) in {path}")
    return vertices, faces


def _object_to_dict(o, base_dir) -> dict:
    d: dict[str, Any] = {"name": o.name, "type": o.type}
    if isinstance(o, Box):
        d["size"] = list(o.size)
    elif isinstance(o, (Cylinder, Capsule)):
        d["radius"], d["length"] = o.radius, o.length
    elif isinstance(o, Sphere):
        d["radius"] = o.radius
    elif isinstance(o, Mesh):
        f = o.file
        if base_dir is not None and o.source:
            f = os.path.relpath(o.source, Path(base_dir).resolve())
        d["file"], d["scale"] = f, o.scale
    d["position"] = list(o.position)
    if not isinstance(o, Sphere):
        d["rpy"] = list(o.rpy)
    return d


def object_rotation(o) -> np.ndarray:
    """(3, 3) rotation of an object's frame in the world."""
    return rotation_from_rpy(np.asarray(o.rpy))
