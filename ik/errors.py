"""The ik package's errors: the toolkit's root error (it lives in ``core.errors``) and bad IK input."""

from tentacle.core.errors import TentacleError


class IKInputError(TentacleError, ValueError):
    """A bad argument to the IK (shape, non-finite or out-of-range value): the message names it."""


__all__ = ["IKInputError", "TentacleError"]
