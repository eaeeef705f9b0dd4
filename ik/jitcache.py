"""Keep numba's on-disk cache of the IK kernels consistent with their sources.

numba keys a cached function on its own file only: when ``ik/planar.py`` changes, the
cached ``ik/kernel.py`` functions that inline it would still be loaded, stale. Before
the kernels are imported, this hashes every jitted source file together and drops the
cached machine code of all of them when the hash differs from the one recorded.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

log = logging.getLogger(__name__)

JIT_MODULES = ("poly", "planar", "kernel", "sweep", "degrade_search", "degrade")


def refresh() -> None:
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in JIT_MODULES:
        digest.update((here / f"{name}.py").read_bytes())
    want = digest.hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "numba-sources.sha256"
    try:
        if stamp.exists() and stamp.read_text().strip() == want:
            return
        removed = 0
        for name in JIT_MODULES:
            for f in cache.glob(f"{name}.*.nb[ic]"):
                f.unlink()
                removed += 1
        cache.mkdir(exist_ok=True)
        stamp.write_text(want + "\n")
        if removed:
            log.info("IK sources changed: dropped %d cached numba files", removed)
    except OSError as exc:  # a read-only install: numba then recompiles or uses its own dir
        log.debug("cannot refresh the numba cache in %s: %s", cache, exc)
