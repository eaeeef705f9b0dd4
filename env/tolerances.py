"""Every numerical tolerance of the env package, named once (trimesh keeps its own the same way)."""

#: Squared length (m^2) below which a segment counts as a point, and the relative size of
#: the cross term below which two segments count as parallel.
PARALLEL_EPS = 1e-18

#: Margin (m) added to every pre-filter bound so that floating-point rounding in the
#: vectorised bounds can never skip a pair that FCL would report as touching.
PREFILTER_MARGIN_M = 1e-6

#: Distance (m) under which the agreement tests treat a pair as touching and do not
#: require the two checkers to agree (contact is where any two exact methods may differ).
CONTACT_TOL_M = 1e-7

#: Smallest total triangle area (m^2) of a usable mesh; below it the mesh is degenerate.
MIN_MESH_AREA_M2 = 1e-12

#: Direction vectors shorter than this (before normalising) are rejected.
MIN_DIRECTION_NORM = 1e-9

#: A witness path's last state must put the tool tip within this distance (m) of its target
#: and its direction within this (unit-vector difference) of the target's direction.
WITNESS_POSE_TOL = 1e-6

#: A witness path's first state must equal the scene's start to within this (radians).
WITNESS_START_TOL_RAD = 1e-9

#: Largest joint step (radians) between the states at which a witness path is re-checked,
#: four times finer than the planners' edge checks (0.02 rad).
WITNESS_RESOLUTION_RAD = 0.005

#: Clearance (m) below which a certified edge check stops and reports the edge colliding
#: (issue 11): conservative advancement takes ever smaller steps towards a contact, and a
#: motion passing within 0.1 mm of an obstacle is not worth proving free.
CA_FLOOR_M = 1e-4

#: States a certified edge check may evaluate before it gives up and reports the edge
#: colliding (undecided is never free). Free 0.3 rad edges in clutter take ~10-40.
CA_MAX_EVALUATIONS = 20_000

#: Largest joint step (radians) between the states a planner's edge check samples before
#: certifying the edge: only to reject colliding edges early (a sample never proves an
#: edge free). Measured on recorded cavity and shelf planning edges, 0.2 rad was the
#: fastest of 0.05-0.8 (benchmarks/RESULTS.md); 0 turns the samples off.
EDGE_PRECHECK_RAD = 0.2

#: ``env.path_clearance`` refines a path until its certified lower bound of the smallest
#: clearance is within this distance (m) of the least clearance actually evaluated.
CLEARANCE_TOL_M = 1e-5

#: A triangle whose doubled area |e1 x e2| is at most this times its longest edge squared
#: (height below 1e-9 of its length) is degenerate: the mesh narrow phase checks it as its
#: three edges, which lie within that height of all its points.
DEGENERATE_TRIANGLE_REL = 1e-9

#: In a certified edge's advancement a link's clearance to a mesh may be a lower bound down
#: to 1 / MESH_CA_SLACK of the exact one (the BVH search stops refining there): each step
#: is then at most that much shorter, and the search visits far fewer triangles.
MESH_CA_SLACK = 1.5
