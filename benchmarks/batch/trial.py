"""One benchmark run: plan, time the path, measure its clearance, and flatten it into a row.

This is what a sandboxed worker process executes (``benchmarks.batch.worker``); the
columns of the row are :data:`COLUMNS`, with units in their names.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import numpy as np

log = logging.getLogger(__name__)

#: Statuses beyond planner.PlanStatus that the batch itself records.
STATUS_ERROR = "error"  # the run raised (bad parameter, bug): reason holds the exception
STATUS_CRASH = "crash"  # the worker process died (segfault, out of memory...)
STATUS_KILLED = "killed"  # the run exceeded the hard timeout and its process was killed
#: OMPL's solve overran its budget (planner.ompl_setup.overran): whatever it found, the run
#: is not a result within the budget, so it is not counted as solved (``overran`` column).
STATUS_OVERRAN = "overran"

#: Every status a row can have, in the order of the OMPL log's enum.
STATUSES = ("solved", "invalid_start", "no_goal", "timeout", "invalid_path",
            STATUS_ERROR, STATUS_CRASH, STATUS_KILLED, STATUS_OVERRAN)


@dataclass(frozen=True)
class Run:
    """One independent run of the batch, reproducible from its fields alone.

    Attributes
    ----------
    run_id : str
        Stable identity (hash of everything below but ``seed``); resume skips known ids.
    experiment : str
        The OMPL experiment (log file) the run belongs to.
    family, scene : str
        Scene family and the scene's key in the batch.
    scene_seed : int
    target : str
        Target name in the scene.
    planner : str
    planner_params : tuple of (name, value)
    strategy : str
    repeat : int
    seed : int
        Seed of the run's ``np.random.Generator`` (derived from the master seed and run_id).
    time_limit_s : float, seconds
    settings : tuple of (name, value)
        planner.PlanSettings overrides.
    model : str
    clearance_samples : int
    """

    run_id: str
    experiment: str
    family: str
    scene: str
    scene_seed: int
    target: str
    planner: str
    planner_params: tuple
    strategy: str
    repeat: int
    seed: int
    time_limit_s: float
    settings: tuple
    model: str
    clearance_samples: int

    @property
    def label(self) -> str:
        """The planner's name in the OMPL log: ``geometric_RRTConnect[all-ranges]``."""
        p = "".join(f",{k}={v}" for k, v in self.planner_params)
        return f"geometric_{self.planner}[{self.strategy}{p}]"


#: Row columns: identity first, then outcome, times (s), lengths (rad), counts, metres.
COLUMNS = (
    "run_id", "experiment", "family", "scene", "scene_seed", "target", "planner",
    "planner_params", "strategy", "label", "repeat", "seed", "time_limit_s",
    "status", "solved", "overran", "correct_strict", "strict_reason", "reason", "ik_level",
    "planning_time_s", "simplification_time_s", "ik_time_s", "goal_time_s",
    "validation_time_s", "total_time_s",
    "path_length_raw_rad", "path_length_rad", "path_states_raw", "path_states",
    "goals_offered", "goals_valid", "collision_checks", "state_checks", "motion_checks",
    "goal_samples",
    "trajectory_exact_s", "trajectory_blended_s", "clearance_min_m",
    "run_wall_time_s", "worker",
)


#: Integer columns (-1 when the run produced no plan result).
_COUNTS = ("ik_level", "path_states_raw", "path_states", "goals_offered", "goals_valid",
           "collision_checks", "state_checks", "motion_checks", "goal_samples")


def base_row(run: Run) -> dict:
    """The identity columns of a run, with every outcome column empty (NaN / unsolved)."""
    row = {c: float("nan") for c in COLUMNS}
    d = asdict(run)
    for k in ("run_id", "experiment", "family", "scene", "scene_seed", "target", "planner",
              "strategy", "repeat", "seed", "time_limit_s"):
        row[k] = d[k]
    row["planner_params"] = ";".join(f"{k}={v}" for k, v in run.planner_params)
    row["label"] = run.label
    row.update(status="", solved=False, overran=False, correct_strict=False, strict_reason="",
               reason="", worker="")
    for k in _COUNTS:
        row[k] = -1
    return row


def failure_row(run: Run, status: str, reason: str, wall_time_s: float = float("nan"),
                worker: str = "") -> dict:
    """A row for a run that produced no plan result (error, crash, killed)."""
    row = base_row(run)
    row.update(status=status, solved=False, reason=reason, run_wall_time_s=float(wall_time_s),
               worker=worker)
    return row


class _Context:
    """Per-process caches: scenes, their checkers (compiled, and FCL for the strict
    re-check, made on first use), the arm and its joint limits."""

    def __init__(self):
        self.arm = None
        self.limits = None
        self.scenes: dict = {}
        self.fcl: dict = {}

    def scene_and_checker(self, scene_key: str, scene_dict: dict, model: str):
        from tentacle import env
        from tentacle import ik

        if self.arm is None:
            from tentacle import driver

            self.arm = ik.Arm()
            self.limits = driver.JointLimits.from_servos(self.arm)
        key = (scene_key, model)
        if key not in self.scenes:
            if len(self.scenes) > 16:  # a worker walks scenes roughly in order
                old = next(iter(self.scenes))
                self.scenes.pop(old)
                self.fcl.pop(old, None)
            scene = env.Scene.from_dict(scene_dict, source=scene_key)
            self.scenes[key] = (scene, env.CollisionChecker(scene, self.arm, model=model))
        return self.scenes[key]

    def fcl_checker(self, scene_key: str, model: str):
        """The FCL back-end checker of a scene already loaded by :meth:`scene_and_checker`."""
        from tentacle import env

        key = (scene_key, model)
        if key not in self.fcl:
            scene = self.scenes[key][0]
            self.fcl[key] = env.CollisionChecker(scene, self.arm, model=model, backend="fcl")
        return self.fcl[key]


_CONTEXT = _Context()


def path_clearance(checker, path: np.ndarray, resolution_rad: float, samples: int) -> float:
    """Smallest clearance (m) over ``samples`` evenly spaced states (start and goal
    included) of the path densified at ``resolution_rad``; NaN when ``samples`` is 0.

    One clearance costs FCL distance queries to every obstacle (about 50 ms in the pipes
    and clutter scenes), so the dense path is subsampled rather than measured at every state.
    """
    from tentacle.core.motion import densify

    if samples <= 0 or len(path) == 0:
        return float("nan")
    D = densify(path, resolution_rad)
    idx = np.unique(np.linspace(0, len(D) - 1, min(samples, len(D))).round().astype(int))
    return float(min(checker.clearance(q) for q in D[idx]))


def execute(run: Run, scene_dict: dict, worker: str = "") -> dict:
    """Run one benchmark run and return its row (never raises for a planning failure).

    Parameters
    ----------
    run : Run
    scene_dict : dict
        The scene as ``env.Scene.to_dict`` gives it.
    worker : str
        Who ran it (host:pid), recorded in the row.
    """
    from tentacle import planner

    t0 = time.perf_counter()
    try:
        scene, checker = _CONTEXT.scene_and_checker(run.scene, scene_dict, run.model)
        settings = planner.PlanSettings(**dict(run.settings))
        rng = np.random.default_rng(run.seed)
        res = planner.plan(scene, run.target, planner=run.planner, strategy=run.strategy,
                           time_limit_s=run.time_limit_s, rng=rng, arm=_CONTEXT.arm,
                           checker=checker, settings=settings,
                           planner_params=dict(run.planner_params))
        row = _result_row(run, res, checker, settings)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, the batch goes on
        log.debug("run %s failed", run.run_id, exc_info=True)
        row = failure_row(run, STATUS_ERROR, f"{type(exc).__name__}: {exc}".splitlines()[0])
    row["run_wall_time_s"] = time.perf_counter() - t0
    row["worker"] = worker
    return row


def _result_row(run: Run, res, checker, settings) -> dict:
    """The row of a run that returned a plan result (solved or not)."""
    from tentacle import driver
    from tentacle.planner import ompl_setup

    row = base_row(run)
    s = res.statistics
    late = ompl_setup.overran(s.planning_time_s, run.time_limit_s)
    solved = bool(res.solved) and not late
    reason = res.reason
    if late:
        reason = (f"solve took {s.planning_time_s:.3f} s of its {run.time_limit_s:g} s budget "
                  f"(planner status {s.planner_status or 'none'}, plan {res.status})")
    row.update(status=STATUS_OVERRAN if late else str(res.status), solved=solved,
               overran=late, reason=reason, ik_level=int(res.level))
    for k in ("planning_time_s", "simplification_time_s", "ik_time_s", "goal_time_s",
              "validation_time_s", "total_time_s"):
        row[k] = float(getattr(s, k))
    for k in _COUNTS[1:]:
        row[k] = int(getattr(s, k))
    if len(res.path_raw):
        row["path_length_raw_rad"] = float(s.path_length_raw_rad)
    if not res.solved:
        return row
    row.update(_strict(run, res))
    row["path_length_rad"] = float(s.path_length_rad)
    if len(res.path) >= 2:
        row["trajectory_exact_s"] = float(driver.time_parameterize(
            res.path, _CONTEXT.limits, mode="exact").duration_s)
        row["trajectory_blended_s"] = float(driver.time_parameterize(
            res.path, _CONTEXT.limits, mode="blended",
            is_valid_many=checker.is_valid_many).duration_s)
    else:
        row["trajectory_exact_s"] = row["trajectory_blended_s"] = 0.0
    row["clearance_min_m"] = path_clearance(checker, res.path, settings.resolution_rad,
                                            run.clearance_samples)
    return row


def _strict(run: Run, res) -> dict:
    """``correct_strict`` and its reason: the solved path re-checked independently (FCL)."""
    from tentacle.benchmarks.batch.strict import strict_failure

    why = strict_failure(res.path, res.start, _CONTEXT.arm, _CONTEXT.fcl_checker(run.scene, run.model),
                         res.T_world_base, res.achieved_position, res.achieved_direction)
    if why:
        log.warning("run %s: solved path fails the strict re-check: %s", run.run_id, why)
    return {"correct_strict": not why, "strict_reason": why}
