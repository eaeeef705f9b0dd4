"""tentacle against the peer planner mplib on the same problems, side by side (issue 11).

Run: ``python -m benchmarks.peers [--families ...] [--seeds 0 1 2 3 4] [--time 1.0]
[--backends compiled fcl] [--out benchmarks/results/peers.csv]`` in an environment with
the ``peers`` extra (mplib needs numpy < 2). Every target of every family scene (seeds and
targets as ``benchmarks.planning_speed``) is planned, in turn and on the same OMPL time
budget, by:

- ``tentacle/all-ranges``: ``planner.plan`` with RRTConnect and every IK range as goal,
  simplification off (as in ``planning_speed``), the compiled checker; and
  ``tentacle/all-ranges-fcl``, the same with the ``fcl`` checker backend as the baseline;
- ``mplib/shipped``: mplib's defaults (RRTConnect range 0.1, its path simplifier on);
- ``mplib/tuned``: RRTConnect's range set like ours (OMPL's default, 0.2 of the joint
  space's extent), simplifier off.

mplib gets the capsule URDF and adjacent-pairs SRDF of ``benchmarks.peers_model`` and, since
its IK needs a full pose, the target with the orientation of the tool frame at the
collision-free IK solution of ours nearest the start. Its paths are re-checked by tentacle's
checker at ``PlanSettings.dense_resolution_rad`` and must end within mplib's own IK
threshold of the target: a path that collides in our model is not solved. One CSV row per
(problem, planner) trial; a per-family table of solved counts, median times and the median
time ratio on the problems both solve.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from typing import Any, Iterable, Iterator

import numpy as np

from tentacle.benchmarks.peers_model import tool_pose
from tentacle.benchmarks.rows import write_csv

COLUMNS = ["family", "seed", "target", "planner", "variant", "backend", "time_limit_s",
           "range_rad",
           "status", "found", "path_valid", "reaches_target", "solved", "goals",
           "ik_time_s", "planning_time_s", "total_time_s", "path_states",
           "goal_position_error_m", "goal_direction_error", "load_1min"]

TENTACLE = "tentacle/all-ranges"
#: The checker backend of ``TENTACLE``; others run as ``tentacle/all-ranges-<backend>``.
DEFAULT_BACKEND = "compiled"
#: Largest goal error (m, and unit-vector norm) that counts as reaching the target for a peer
#: path: mplib's own IK success threshold (position error plus quaternion error < 1e-3).
PEER_GOAL_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Problem:
    """One planning query, shared by every planner.

    Attributes
    ----------
    family, seed, target : the scene family, its seed and the target's name
    scene : env.Scene
    start : (6,) float, radians
    p_base, d_base : (3,) float: the target's position (m) and unit direction, base frame
    q_hint : (6,) float, radians: our collision-free IK solution nearest the start
    T_base_goal : (4, 4) float: the full tool pose at ``q_hint`` (mplib's IK goal)
    """

    family: str
    seed: int
    target: str
    scene: Any
    start: np.ndarray
    p_base: np.ndarray
    d_base: np.ndarray
    q_hint: np.ndarray
    T_base_goal: np.ndarray


def goal_hint(arm, checker, p_base, d_base, start) -> np.ndarray | None:
    """Our collision-free IK solution (6,) of a base-frame pose nearest ``start``, or None."""
    from tentacle.env.families import ik_candidates

    Q = ik_candidates(arm, p_base, d_base)
    Q = Q[checker.is_valid_many(Q)] if len(Q) else Q
    if len(Q) == 0:
        return None
    return Q[int(np.argmin(np.linalg.norm(Q - start, axis=1)))]


def problems(families: Iterable[str], seeds: Iterable[int], arm) -> Iterator[tuple]:
    """Yield ``(Problem, checker)`` for every target of every family scene."""
    from tentacle import env

    for family in families:
        for seed in seeds:
            scene = env.generate(family, seed, arm=arm)
            checker = env.CollisionChecker(scene, arm)
            start = scene.start_array
            for t in scene.targets:
                p, d = scene.target_in_base(t.name)
                q = goal_hint(arm, checker, p, d, start)
                if q is None:  # the families guarantee a witness; say so if one is missing
                    raise RuntimeError(f"{family} seed {seed} {t.name}: no valid IK solution")
                yield Problem(family, seed, t.name, scene, start, p, d, q,
                              tool_pose(arm, q)), checker


def tentacle_range_rad(arm) -> float:
    """RRTConnect's ``range`` in tentacle's joint space, as OMPL sets it (radians)."""
    from tentacle.planner import ompl_setup as om
    from tentacle.planner.settings import PlanSettings

    with om.ompl_log():
        problem = om.joint_problem(arm.limits_array, lambda q: True, lambda a, b, r: None,
                                   PlanSettings().resolution_rad)
        rrt = om.make_planner(problem, om.planner_spec("RRTConnect"), {})
        value = float(rrt.getRange())
        del rrt, problem
    return value


def goal_errors(arm, q, p_base, d_base) -> tuple[float, float]:
    """Position (m) and direction (unit-vector norm) errors of FK(q) from the target."""
    p, d = arm.fk(np.asarray(q, float))
    return float(np.linalg.norm(p - p_base)), float(np.linalg.norm(d - d_base))


def verify_path(path, problem: Problem, arm, checker,
                tolerance: float = PEER_GOAL_TOLERANCE) -> tuple[bool, bool, float, float]:
    """Tentacle's verdict on a path (K, 6): densely valid, reaches the target, and the errors.

    Valid: starts at the start, within the limits and collision-free at every state of
    ``planner.densify(path, PlanSettings().dense_resolution_rad)``.
    """
    from tentacle.env import path_is_free
    from tentacle.planner.settings import PlanSettings

    path = np.asarray(path, dtype=float).reshape(-1, 6)
    if len(path) == 0:
        return False, False, float("nan"), float("nan")
    starts = bool(np.allclose(path[0], problem.start, atol=1e-6, rtol=0))
    valid = starts and path_is_free(path, checker, PlanSettings().dense_resolution_rad,
                                    method="states")
    ep, ed = goal_errors(arm, path[-1], problem.p_base, problem.d_base)
    return valid, (ep <= tolerance and ed <= tolerance), ep, ed


def _row(problem: Problem, planner: str, variant: str, time_limit_s: float,
         range_rad: float, **fields) -> dict:
    row = {"family": problem.family, "seed": problem.seed, "target": problem.target,
           "planner": planner, "variant": variant, "time_limit_s": time_limit_s,
           "range_rad": range_rad, "load_1min": os.getloadavg()[0]}
    row.update(fields)
    row["solved"] = int(bool(row["found"]) and bool(row["path_valid"])
                        and bool(row["reaches_target"]))
    for k in ("found", "path_valid", "reaches_target"):
        row[k] = int(bool(row[k]))
    return row


def run_tentacle(problem: Problem, arm, checker, time_limit_s: float, range_rad: float,
                 verifier=None) -> dict:
    """One tentacle trial (RRTConnect + all-ranges, simplification off) with ``checker``;
    its path is re-checked by ``verifier`` (default ``checker``)."""
    from tentacle import planner

    r = planner.plan(problem.scene, problem.target, planner="RRTConnect",
                     strategy="all-ranges", time_limit_s=time_limit_s,
                     rng=np.random.default_rng(problem.seed), arm=arm, checker=checker,
                     settings=planner.PlanSettings(simplify=False))
    s = r.statistics
    valid, reaches, ep, ed = verify_path(r.path, problem, arm, verifier or checker)
    backend = checker.backend
    variant = "all-ranges" if backend == DEFAULT_BACKEND else f"all-ranges-{backend}"
    return _row(problem, "tentacle", variant, time_limit_s, range_rad, backend=backend,
                status=str(r.status), found=r.solved, path_valid=valid, reaches_target=reaches,
                goals=s.goals_offered, ik_time_s=s.ik_time_s,
                planning_time_s=s.planning_time_s, total_time_s=s.total_time_s,
                path_states=len(r.path), goal_position_error_m=ep, goal_direction_error=ed)


def run_mplib(problem: Problem, mscene, variant, arm, checker, time_limit_s: float) -> dict:
    """One mplib trial, its path verified by tentacle's checker."""
    r = mscene.plan(problem.start, problem.T_base_goal, variant, time_limit_s, problem.seed)
    valid, reaches, ep, ed = verify_path(r.path, problem, arm, checker)
    return _row(problem, "mplib", variant.name, time_limit_s, variant.rrt_range, backend="",
                status=r.status, found=r.found, path_valid=valid, reaches_target=reaches,
                goals=r.goals, ik_time_s=r.ik_time_s, planning_time_s=r.planning_time_s,
                total_time_s=r.total_time_s, path_states=len(r.path),
                goal_position_error_m=ep, goal_direction_error=ed)


def variants(range_rad: float) -> list:
    """mplib as shipped, and tuned with tentacle's range and no simplifier."""
    from tentacle.benchmarks.peers_mplib import MplibVariant

    return [MplibVariant("shipped"),
            MplibVariant("tuned", rrt_range=range_rad, simplify=False)]


def run(families, seeds, time_limit_s: float, backends=(DEFAULT_BACKEND,),
        progress: bool = True) -> Iterator[dict]:
    """Yield one row per (problem, planner) trial; the planners take turns per problem.

    ``backends``: tentacle's checker backends to plan with (``env.CollisionChecker``'s
    ``backend``); every path is verified by the default backend's checker.
    """
    from tentacle import env
    from tentacle import ik
    from tentacle.benchmarks.peers_mplib import MplibScene

    arm = ik.Arm()
    range_rad = tentacle_range_rad(arm)
    peer = variants(range_rad)
    scene_key, mscene, ours = None, None, []
    for problem, checker in problems(families, seeds, arm):
        if scene_key != (problem.family, problem.seed):
            scene_key = (problem.family, problem.seed)
            mscene = MplibScene(problem.scene, arm, checker.links)
            ours = [checker if b == checker.backend else
                    env.CollisionChecker(problem.scene, arm, backend=b) for b in backends]
        rows = [run_tentacle(problem, arm, c, time_limit_s, range_rad, checker) for c in ours]
        rows += [run_mplib(problem, mscene, v, arm, checker, time_limit_s) for v in peer]
        if progress:
            cells = "  ".join(f"{r['variant']}:{'ok' if r['solved'] else '--'} "
                              f"{r['total_time_s'] * 1e3:7.1f} ms" for r in rows)
            print(f"  {problem.family:9s} {problem.seed} {problem.target:16s} {cells}",
                  flush=True)
        yield from rows


def _label(row) -> str:
    return f"{row['planner']}/{row['variant']}"


def summarise(rows, reference: str = TENTACLE) -> list[dict]:
    """Per family (and ``"all"``) and planner: solved count, paths the planner reported
    but tentacle's check rejected, median time of its solved trials, and the medians of
    (its time / the reference's time) over the problems both solve, for the whole query
    (``total_time_s``) and for OMPL's solve alone (``planning_time_s``)."""
    by_problem: dict = {}
    for r in rows:
        by_problem.setdefault((r["family"], r["seed"], r["target"]), {})[_label(r)] = r
    labels = sorted({_label(r) for r in rows},
                    key=lambda s: (s != reference, not s.startswith("tentacle"), s))
    out = []
    for family in sorted({r["family"] for r in rows}) + ["all"]:
        trials = [v for (f, _, _), v in sorted(by_problem.items()) if family in (f, "all")]
        for label in labels:
            mine = [t[label] for t in trials if label in t]
            solved = [r for r in mine if r["solved"]]
            rejected = sum(1 for r in mine if r.get("found") and not r["solved"])
            both = [(t[label], t[reference]) for t in trials if label in t and reference in t
                    and t[label]["solved"] and t[reference]["solved"]]

            def ratio(key):
                return (float(np.median([a[key] / b[key] for a, b in both])) if both
                        else float("nan"))

            out.append({"family": family, "planner": label, "problems": len(mine),
                        "solved": len(solved), "rejected": rejected,
                        "median_solved_time_ms": float(np.median(
                            [r["total_time_s"] for r in solved]) * 1e3) if solved else float("nan"),
                        "both_solved": len(both), "median_time_ratio": ratio("total_time_s"),
                        "median_planning_ratio": ratio("planning_time_s")})
    return out


def print_table(summary) -> None:
    """The per-family table: rejected = reported paths that fail tentacle's dense re-check
    or miss the target; ratios = the planner's time / tentacle's (whole query, and OMPL's
    solve alone), medians on the problems both solve."""
    print(f"{'family':9s} {'planner':24s} {'solved':>8s} {'rejected':>8s} {'median ms':>10s} "
          f"{'both':>5s} {'time / tentacle':>16s} {'solve / tentacle':>17s}")
    for s in summary:
        print(f"{s['family']:9s} {s['planner']:24s} {s['solved']:>3d}/{s['problems']:<4d} "
              f"{s['rejected']:>8d} {s['median_solved_time_ms']:>10.1f} {s['both_solved']:>5d} "
              f"{s['median_time_ratio']:>16.2f} {s['median_planning_ratio']:>17.2f}")


def main(argv=None) -> int:
    from tentacle import env

    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers")
    ap.add_argument("--families", nargs="+", default=list(env.FAMILIES))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--time", type=float, default=1.0,
                    help="OMPL time limit per query, seconds, the same for every planner")
    ap.add_argument("--backends", nargs="+", default=[DEFAULT_BACKEND, "fcl"],
                    choices=list(env.collision.BACKENDS),
                    help="tentacle's checker backends, each planned as its own trial")
    ap.add_argument("--out", default="benchmarks/results/peers.csv")
    args = ap.parse_args(argv)
    try:
        import mplib  # noqa: F401
    except ImportError:
        print("benchmarks.peers needs mplib: pip install -e '.[peers]' (mplib needs numpy<2)")
        return 2
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    rows = list(run(args.families, args.seeds, args.time, args.backends))
    out = write_csv(args.out, rows, COLUMNS)
    print(f"{len(rows)} rows -> {out}")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print_table(summarise(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
