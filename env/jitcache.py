"""The collision kernels' numba cache, keyed on all their sources (``tentacle.core.jitcache``).

``fastcheck`` compiles ``narrowphase``'s functions in, ``broadphase`` too, and numba freezes
the constants of ``tolerances`` into them: an edit of any of these files must recompile every
kernel of the group. A module whose functions or constants a kernel compiles in is one more
name in ``JIT_MODULES``. ``env/__init__.py`` calls :func:`refresh`
before it imports them.
"""

from __future__ import annotations

from tentacle.core import jitcache

JIT_MODULES = ("tolerances", "narrowphase", "broadphase", "links", "meshphase", "fastcheck",
               "sightline", "cover", "coverphase")
COLD_COMPILE_S = 50.0  # the whole group, once, on the 2-core development machine


def refresh() -> jitcache.SourceGroup:
    """Key the collision kernels' cache on every env source they compile in."""
    return jitcache.key_on_sources("collision kernels", __file__, JIT_MODULES, COLD_COMPILE_S)
