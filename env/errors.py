"""The env package's error: a scene file or scene description that cannot be used."""

from __future__ import annotations

from tentacle.ik.errors import TentacleError


class SceneError(TentacleError, ValueError):
    """A scene is malformed: the message names the file, the object and the field."""
