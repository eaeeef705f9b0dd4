"""numba's on-disk cache keyed on every source a kernel compiles in, and a word when it compiles.

numba keys a cached function on its own file only: ``env/fastcheck.py``'s kernels compile
``env/narrowphase.py``'s functions in, so after an edit of narrowphase the cached fastcheck
kernels would keep running the old code. A package declares its jitted modules as one group
with :func:`key_on_sources` before it imports them; every function defined in a file of the
group is then cached under a stamp that hashes all the group's files, so an edit of any of
them makes numba recompile the lot (its index check rejects the old stamp) and nothing stale
is ever loaded. The first compilation in a process (a cold cache) logs one warning: what is
compiled, about how long it takes once, and where the cache lives.
"""

from __future__ import annotations

import hashlib
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from numba.core import caching, config, event

# numba >= 0.61 names it CacheImpl; before, _CacheImpl (its locator list is the hook we use)
_CacheImpl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SourceGroup:
    """Modules compiled into each other, cached under one stamp.

    Attributes
    ----------
    name : what the group is, for the cold-compile line ("IK kernels")
    files : the group's source files, resolved
    cold_compile_s : about how long compiling the whole group takes once, in seconds
    """

    name: str
    files: tuple[Path, ...]
    cold_compile_s: float

    def stamp(self) -> str:
        """sha256 of every file's name and bytes: changes when any of them does."""
        digest = hashlib.sha256()
        for f in self.files:
            digest.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
        return digest.hexdigest()


_GROUPS: dict[Path, SourceGroup] = {}  # resolved source file -> its group
_STAMPS: dict[tuple, str] = {}  # (group name, files' (mtime, size)) -> stamp
_NOTICE = {"shown": False, "compiled": 0}


def key_on_sources(name: str, package_file: str, modules: Sequence[str],
                   cold_compile_s: float) -> SourceGroup:
    """Cache every jitted function of ``modules`` under a stamp of all their sources.

    Call it before the modules are imported (numba picks a function's cache locator when
    the function is decorated), e.g. first thing in the package's ``__init__.py``.

    Parameters
    ----------
    name : what the group is, for the cold-compile line ("env collision kernels")
    package_file : ``__file__`` of a module in the package directory holding the modules
    modules : module names in that directory whose jitted functions call each other
        (adding a module that a kernel compiles in is adding its name here)
    cold_compile_s : about how long the group takes to compile once, in seconds

    Returns
    -------
    group : the group registered
    """
    here = Path(package_file).resolve().parent
    group = SourceGroup(name, tuple(here / f"{m}.py" for m in modules), float(cold_compile_s))
    missing = [str(f) for f in group.files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"jitted sources of {name} not found: {', '.join(missing)}")
    _install()
    for f in group.files:
        _GROUPS[f] = group
    return group


def compile_count() -> int:
    """How many functions of the groups this process compiled (cache misses) so far."""
    return _NOTICE["compiled"]


def group_of(path: str | os.PathLike) -> SourceGroup | None:
    """The group a source file belongs to, or None if it is keyed on itself alone."""
    return _GROUPS.get(Path(path).resolve())


def cache_dir_of(path: str | os.PathLike) -> Path | None:
    """Where numba keeps the cache of a source file's functions (None: no usable place)."""
    inner = _inner_locator(_probe, str(Path(path).resolve()))
    return None if inner is None else Path(inner.get_cache_path())


def _probe():  # a stand-in function for asking numba's locators about a file
    pass


def _group_stamp(group: SourceGroup) -> str:
    # Re-hash only when a file's mtime or size changed since (numba asks once per function).
    key = (group.name,) + tuple((st.st_mtime_ns, st.st_size)
                                for st in (f.stat() for f in group.files))
    if key not in _STAMPS:
        _STAMPS[key] = group.stamp()
    return _STAMPS[key]


def _inner_locator(py_func, py_file: str):
    """The locator numba itself would pick for this file (in-tree, user-wide, ...)."""
    for cls in _CacheImpl._locator_classes:
        if cls is _GroupLocator:
            continue
        loc = cls.from_function(py_func, py_file)
        if loc is not None:
            return loc
    return None


class _GroupLocator:
    """numba's own locator for the file, with the stamp of the file's whole group."""

    def __init__(self, inner, group: SourceGroup):
        self._inner = inner
        self._group = group

    @classmethod
    def from_function(cls, py_func, py_file):
        group = group_of(py_file)
        if group is None:
            return None
        inner = _inner_locator(py_func, py_file)
        return None if inner is None else cls(inner, group)

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    def get_source_stamp(self):
        return ("tentacle.core.jitcache/1", _group_stamp(self._group))


class _CompileNotice(event.Listener):
    """Listens to numba's compile events: the first one of a keyed group logs one line."""

    def __init__(self):
        super().__init__()
        self._depth = 0
        self._t0 = 0.0
        self._group: SourceGroup | None = None

    def on_start(self, event):
        if self._depth == 0:
            self._t0 = time.perf_counter()
            self._group = None
        self._depth += 1
        py_func = getattr(event.data.get("dispatcher"), "py_func", None)
        file = getattr(getattr(py_func, "__code__", None), "co_filename", None)
        group = group_of(file) if file else None
        if group is None:
            return
        _NOTICE["compiled"] += 1
        if self._group is None:
            self._group = group
            if not _NOTICE["shown"]:
                _NOTICE["shown"] = True
                budget = sum({g.name: g.cold_compile_s for g in _GROUPS.values()}.values())
                log.warning("compiling tentacle's %s (cold numba cache): up to about %.0f s, once; "
                            "cache in %s", group.name, budget, cache_dir_of(file))

    def on_end(self, event):
        self._depth -= 1
        if self._depth == 0 and self._group is not None:
            log.info("compiled %s in %.1f s", self._group.name, time.perf_counter() - self._t0)


def _install() -> None:
    """Put the group locator first in numba's list and listen to compile events (once)."""
    if _CacheImpl._locator_classes and _CacheImpl._locator_classes[0] is _GroupLocator:
        return
    _CacheImpl._locator_classes.insert(0, _GroupLocator)
    event.register("numba:compile", _CompileNotice())
    if getattr(config, "CACHE_LOCATOR_CLASSES", None):  # numba then ignores the list above
        log.warning("NUMBA_CACHE_LOCATOR_CLASSES is set: tentacle's kernels are cached on their "
                    "own file only and can run stale code after an edit of another")
