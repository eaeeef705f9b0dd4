"""What the viewer and the pictures draw of a tour: its file (``planner.tourfile.TourFile``),
the whole tour timed as one trajectory, and the visiting number of each target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle.planview import PlanView


@dataclass(frozen=True, eq=False)
class TourView(PlanView):
    """A tour ready to draw; plays like a plan (``trajectory`` runs leg after leg, stopping
    at every target: the executor's exact timing, without the dwell).

    Attributes
    ----------
    file : planner.TourFile
    trajectory : the timed path of every leg, or None for a tour without legs
    goal_source : None
    """

    @property
    def status(self) -> str:
        return "solved" if self.file.legs else "empty"

    @property
    def goal(self) -> np.ndarray | None:
        return self.file.legs[-1].goal if self.file.legs else None

    @property
    def model(self) -> str:
        return self.file.model

    @property
    def level(self) -> int:
        levels = [leg.level for leg in self.file.legs if leg.level is not None]
        return min(levels) if levels else 5

    @property
    def solved(self) -> bool:
        return bool(self.file.legs)

    @property
    def numbers(self) -> dict[str, int]:
        """Target name -> its place in the visiting order (1 first)."""
        return {name: k for k, name in enumerate(self.file.order, start=1)}

    @property
    def stops(self) -> np.ndarray:
        """(n, 6) the configuration reached at each target, in visiting order."""
        return np.array([leg.goal for leg in self.file.legs]).reshape(-1, 6)

    def title(self) -> str:
        tf = self.file
        skipped = f", {len(tf.skipped)} skipped" if tf.skipped else ""
        if not tf.legs:
            return f"tour: no target visited{skipped}"
        return (f"tour of {len(tf.legs)} targets ({tf.order_mode or 'given'} order, "
                f"{tf.strategy or '?'}){skipped}: {self.trajectory.duration_s:.2f} s of motion")


def read_tour_view(path) -> TourView:
    """Read a ``tentacle.tour/1`` file and time it as the executor would (exact mode,
    servo limits). Raises ``planner.PlanFileError`` naming the file and the key."""
    from tentacle.planner.tourfile import TourFile
    from tentacle.content import timed_path

    tf = TourFile.read(path)
    return TourView(tf, timed_path(tf) if tf.legs else None, None)
