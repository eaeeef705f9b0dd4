"""Reading a planner's ``plan.json`` (schema ``tentacle.plan/1``): what the driver needs from it.

The planner writes the file; the driver checks the keys it uses (the arm, the start and the
joint path, the scene for collision checks) and names the key in every error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from driver.errors import DriverInputError
from ik.arm import Arm

SCHEMA = "tentacle.plan/1"
# The path's first waypoint must be the plan's start to this tolerance (radians).
START_TOL_RAD = 1e-6


@dataclass(frozen=True, eq=False)
class Plan:
    """The executable part of a plan file.

    Attributes
    ----------
    path_file : Path, where the plan was read from
    arm : ik.arm.Arm, from ``arm.lengths`` and ``arm.limits``
    start : (6,) float, radians
    path : (K, 6) float, radians, K >= 2, ``path[0] == start``
    scene : Path or None, the scene YAML (resolved against the plan file's folder)
    model : str, the collision model the planner used
    status : str
    target_name : str or None
    """

    path_file: Path
    arm: Arm
    start: np.ndarray
    path: np.ndarray
    scene: Path | None
    model: str
    status: str
    target_name: str | None


def _err(path, key, msg) -> DriverInputError:
    return DriverInputError(f"{path}: key {key!r}: {msg}")


def _floats(data, key, shape, path) -> np.ndarray:
    try:
        arr = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise _err(path, key, f"must be numbers, got {data!r:.80}") from None
    if shape is not None and arr.shape != shape:
        raise _err(path, key, f"must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise _err(path, key, "contains non-finite values")
    return arr


def load_plan(path) -> Plan:
    """Read and validate a ``tentacle.plan/1`` file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        Naming the offending key: wrong schema, a status other than ``"solved"``, missing
        or malformed ``arm``, ``start`` or ``path``, a path outside the arm's limits or not
        starting at ``start``.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DriverInputError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise DriverInputError(f"{path}: the plan must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise _err(path, "schema", f"must be {SCHEMA!r}, got {data.get('schema')!r}")
    for key in ("arm", "start", "path", "status"):
        if key not in data:
            raise _err(path, key, "missing")
    status = data["status"]
    if status != "solved":
        raise _err(path, "status", f"is {status!r}: the planner found no path, nothing to execute")
    arm_d = data["arm"]
    if not isinstance(arm_d, dict) or "lengths" not in arm_d or "limits" not in arm_d:
        raise _err(path, "arm", "must be an object with 'lengths' (7 m) and 'limits' (6 rad)")
    lengths = _floats(arm_d["lengths"], "arm.lengths", (7,), path)
    limits = _floats(arm_d["limits"], "arm.limits", (6,), path)
    try:
        arm = Arm(lengths=tuple(lengths), limits=tuple(limits))
    except ValueError as exc:
        raise _err(path, "arm", str(exc)) from None
    start = _floats(data["start"], "start", (6,), path)
    Q = _floats(data["path"], "path", None, path)
    if Q.ndim != 2 or Q.shape[1] != 6 or Q.shape[0] < 2:
        raise _err(path, "path", f"must be a list of K >= 2 joint vectors of 6 radians, got shape {Q.shape}")
    if np.max(np.abs(Q[0] - start)) > START_TOL_RAD:
        raise _err(path, "path", "does not begin at 'start'")
    over = np.argwhere(np.abs(Q) > arm.limits_array)
    if over.size:
        k, j = (int(v) for v in over[0])
        raise _err(path, "path", f"waypoint {k} joint {j + 1} = {Q[k, j]:.4f} rad is outside the arm's limits")
    scene = data.get("scene")
    if scene is not None and not isinstance(scene, str):
        raise _err(path, "scene", "must be a path string or null")
    scene_path = (path.parent / scene).resolve() if scene else None
    target = data.get("target") or {}
    return Plan(
        path_file=path,
        arm=arm,
        start=start,
        path=Q,
        scene=scene_path,
        model=str(data.get("model", "capsules")),
        status=status,
        target_name=target.get("name") if isinstance(target, dict) else None,
    )
