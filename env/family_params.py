"""The parameters of ``env.generate``: their types and allowed ranges, checked before any work.

Every family parameter has a type and a range here; an unknown name, a wrong type or an
out-of-range value raises :class:`GenerationError` (a SceneError and a ValueError) naming
the parameter and what it allows (issue 16), so ``n_objects=1e8`` is refused at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tentacle.env.errors import SceneError


class GenerationError(SceneError):
    """A generation parameter is unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class Param:
    """One parameter: ``kind`` int, float, bool, pair (lo <= hi), vec3 or box3; range [lo, hi]."""

    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    doc: str = ""

    def describe(self) -> str:
        what = {"int": "an integer", "float": "a number", "bool": "true or false",
                "pair": "two numbers [lo, hi] with lo <= hi", "vec3": "three numbers",
                "box3": "three [lo, hi] pairs"}[self.kind]
        if self.kind == "bool":
            return what
        return f"{what} in [{self.lo:g}, {self.hi:g}]"


#: Parameters every family takes.
COMMON = {
    "targets": Param("int", 1, 64, "targets to keep"),
    "clearance_m": Param("float", 0.0, 0.05, "clearance (m) of the start and witness configurations"),
    "limit_margin_deg": Param("float", 0.0, 90.0, "degrees every joint keeps inside its limit"),
    "certify": Param("bool", doc="find a witness path per target"),
    "certify_time_s": Param("float", 0.01, 600.0, "witness search budget per target (s)"),
    "base_position": Param("vec3", -100.0, 100.0, "base origin in the world (m)"),
    "base_yaw_range": Param("float", 0.0, math.pi, "base yaw drawn in +- this (rad)"),
    "max_attempts": Param("int", 1, 1000, "layouts tried before giving up"),
}

#: Each family's own parameters.
FAMILY = {
    "shelf": {
        "rows": Param("int", 1, 6), "cols": Param("int", 1, 6),
        "cell_m": Param("float", 0.06, 0.3), "depth_m": Param("float", 0.03, 0.3),
        "board_m": Param("float", 0.002, 0.05), "box_density": Param("float", 0.0, 1.0),
    },
    "pipes": {
        "n_front": Param("int", 1, 8), "n_back": Param("int", 1, 8),
        "radius_range_m": Param("pair", 0.002, 0.05),
    },
    "cavity": {
        "size_m": Param("float", 0.06, 0.3), "wall_m": Param("float", 0.002, 0.03),
        "opening_m": Param("float", 0.02, 0.3),
    },
    "occluded": {
        "plate_m": Param("pair", 0.02, 0.5), "gap_m": Param("float", 0.03, 0.3),
    },
    "clutter": {
        "n_objects": Param("int", 0, 1000), "size_range_m": Param("pair", 0.002, 0.2),
        "workspace_m": Param("box3", -1.0, 1.0),
    },
}


def _number(name: str, p: Param, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
    if not p.lo <= v <= p.hi:
        raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
    return float(v)


def check_value(name: str, p: Param, v):
    """``v`` converted to the parameter's type; GenerationError if it is not allowed."""
    if p.kind == "bool":
        if not isinstance(v, bool):
            raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
        return v
    if p.kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
        _number(name, p, v)
        return int(v)
    if p.kind == "float":
        return _number(name, p, v)
    n = 3 if p.kind in ("vec3", "box3") else 2
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
    if p.kind == "box3":
        return tuple(check_value(f"{name}[{i}]", Param("pair", p.lo, p.hi), x)
                     for i, x in enumerate(v))
    out = tuple(_number(name, p, x) for x in v)
    if p.kind == "pair" and out[0] > out[1]:
        raise GenerationError(f"parameter {name} must be {p.describe()}, got {v!r}")
    return out


def check_params(family: str, params: dict, limits_deg) -> dict:
    """Validated copies of ``params`` for ``family``; GenerationError on the first bad one."""
    allowed = {**COMMON, **FAMILY[family]}
    out = {}
    for name, v in params.items():
        if name not in allowed:
            raise GenerationError(f"unknown parameter {name!r} for family {family}; "
                                  f"allowed: {', '.join(sorted(allowed))}")
        out[name] = check_value(name, allowed[name], v)
    margin = out.get("limit_margin_deg")
    if margin is not None and margin >= min(limits_deg):
        raise GenerationError(f"parameter limit_margin_deg must be smaller than every joint's "
                              f"limit ({min(limits_deg):.3g} deg), got {margin!r}")
    if family == "cavity" and out.get("opening_m", 0.075) >= out.get("size_m", 0.13):
        raise GenerationError("parameter opening_m must be smaller than size_m, got "
                              f"{out.get('opening_m', 0.075)!r} >= {out.get('size_m', 0.13)!r}")
    return out
