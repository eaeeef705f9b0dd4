"""The toolkit's exception base. Bad input raises ``ValueError`` or a ``TentacleError``."""


class TentacleError(Exception):
    """Base of the toolkit's own errors (``SceneError``, ``DriverError``, ...)."""
