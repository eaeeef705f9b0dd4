"""Tolerances that more than one package relies on, named once (each package keeps its own
private ones in its own tolerances module, such as ``env.tolerances``)."""

#: A plan's path must begin at its start to this tolerance (radians, per joint). The planner
#: writes ``path[0] = start`` exactly; the slack only absorbs a text round trip.
PLAN_START_TOL_RAD = 1e-9

#: Default clearance margin (m) of planned paths and of execution's re-check
#: (``planner.PlanSettings.clearance_m``, the CLI's ``--clearance``), chosen from
#: benchmarks/clearance_sweep.py (README, "Clearance margin").
DEFAULT_CLEARANCE_M = 0.001

#: Largest clearance margin (m) a checker accepts: far above any tendon slack or calibration
#: error of the arm, low enough that a typo (5 for 0.005) is refused instead of making
#: every state invalid.
MAX_CLEARANCE_M = 0.05
