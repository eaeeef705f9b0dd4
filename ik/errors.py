"""Re-export of the toolkit's root error for ``ik`` (it lives in ``core.errors``)."""

from core.errors import TentacleError

__all__ = ["TentacleError"]
