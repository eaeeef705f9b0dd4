"""Tolerances that more than one package relies on, named once (each package keeps its own
private ones in its own tolerances module, such as ``env.tolerances``)."""

#: A plan's path must begin at its start to this tolerance (radians, per joint). The planner
#: writes ``path[0] = start`` exactly; the slack only absorbs a text round trip.
PLAN_START_TOL_RAD = 1e-9
