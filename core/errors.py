"""The toolkit's exception base. Bad input raises a ``TentacleError`` (also a ``ValueError``
where it is one)."""


class TentacleError(Exception):
    """Base of the toolkit's own errors (``SceneError``, ``DriverError``, ...)."""
