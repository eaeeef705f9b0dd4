"""``read_motion``: a plan or a tour file, parsed once and read by its schema.

``tentacle execute`` and the viewer take either file; this reads the JSON once and hands
the mapping to :meth:`planner.Plan.from_dict` or :meth:`planner.Tour.from_dict`.
"""

from __future__ import annotations

from pathlib import Path

from tentacle.planner.planfile import SCHEMA, Plan, file_error, read_json
from tentacle.planner.tourfile import TOUR_SCHEMA, Tour

#: The schemas :func:`read_motion` reads.
MOTION_SCHEMAS = (SCHEMA, TOUR_SCHEMA)


def read_motion(path) -> Plan | Tour:
    """The plan (``tentacle.plan/1``) or tour (``tentacle.tour/1``) in ``path``.

    Raises
    ------
    PlanFileError
        Naming the file and the key: unreadable, not JSON, another schema, or a key that
        does not fit its schema.
    """
    path = Path(path)
    data = read_json(path)
    schema = data.get("schema")
    if schema == SCHEMA:
        return Plan.from_dict(data, path)
    if schema == TOUR_SCHEMA:
        return Tour.from_dict(data, path)
    raise file_error(path, "schema", f"must be one of {list(MOTION_SCHEMAS)}, got {schema!r}")
