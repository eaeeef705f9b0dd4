"""The inspection camera on the tool axis: field of view, working distance, incidence limit.

Issue 25: what ``planner.plan_inspection`` plans for and the ``coverage`` section of
tour.json records (``camera``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tentacle.core.errors import TentacleError


class InspectionError(TentacleError, ValueError):
    """Bad input to ``plan_inspection``: an unknown part, a bad camera, spacing or coverage."""


@dataclass(frozen=True)
class Camera:
    """The camera (or probe) on the tool axis.

    Attributes
    ----------
    fov_deg : float, degrees
        Full cone angle of the field of view, in (0, 180).
    standoff_min_m, standoff_max_m : float, metres
        Working distance: a surface point is seen between these distances from the tool tip,
        ``0 <= min < max``.
    incidence_deg : float, degrees
        Largest angle between the view ray and the surface normal, in (0, 90].
    """

    fov_deg: float = 60.0
    standoff_min_m: float = 0.02
    standoff_max_m: float = 0.08
    incidence_deg: float = 60.0

    def __post_init__(self):
        for name in ("fov_deg", "standoff_min_m", "standoff_max_m", "incidence_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InspectionError(f"camera {name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not 0.0 < self.fov_deg < 180.0:
            raise InspectionError(f"camera fov_deg must be in (0, 180), got {self.fov_deg:g}")
        if self.standoff_min_m < 0.0:
            raise InspectionError(f"camera standoff_min_m must be >= 0, got "
                                  f"{self.standoff_min_m:g}")
        if not self.standoff_min_m < self.standoff_max_m:
            raise InspectionError(f"camera standoff_min_m must be < standoff_max_m, got "
                                  f"{self.standoff_min_m:g} >= {self.standoff_max_m:g}")
        if not 0.0 < self.incidence_deg <= 90.0:
            raise InspectionError(f"camera incidence_deg must be in (0, 90], got "
                                  f"{self.incidence_deg:g}")

    @property
    def standoff_mid_m(self) -> float:
        return 0.5 * (self.standoff_min_m + self.standoff_max_m)

    def to_dict(self) -> dict:
        return {"fov_deg": self.fov_deg, "standoff_min_m": self.standoff_min_m,
                "standoff_max_m": self.standoff_max_m, "incidence_deg": self.incidence_deg}
