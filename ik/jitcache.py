"""The IK kernels' numba cache, keyed on all their sources (``tentacle.core.jitcache``).

The jitted IK modules inline each other (kernel <- planar <- poly, ...): an edit of any one
must recompile all, so they are one group. ``ik/__init__.py`` calls :func:`refresh` before
it imports them.
"""

from __future__ import annotations

from tentacle.core import jitcache

JIT_MODULES = ("poly", "planar", "kernel", "sweep", "degrade_search", "degrade", "damped")
COLD_COMPILE_S = 40.0  # the whole group, once, on the 2-core development machine


def refresh() -> jitcache.SourceGroup:
    """Key the IK kernels' cache on every IK source they compile in."""
    return jitcache.key_on_sources("IK kernels", __file__, JIT_MODULES, COLD_COMPILE_S)
