"""The toolkit's exception base. Bad input raises a ``TentacleError`` (also a ``ValueError``
where it is one)."""


class TentacleError(Exception):
    """Base of the toolkit's own errors (``SceneError``, ``DriverError``, ...)."""


class InputError(TentacleError, ValueError):
    """A value given to the toolkit is malformed or out of range (packages subclass it or
    raise their own ``TentacleError`` + ``ValueError``)."""


def six_positive(x, name: str) -> tuple[float, ...]:
    """``x`` as 6 finite positive floats (per-joint or per-motor limits), else ``InputError``."""
    import numpy as np

    arr = np.asarray(x, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise InputError(f"{name} must be 6 finite positive values, got {np.asarray(x).tolist()}")
    return tuple(float(v) for v in arr)
