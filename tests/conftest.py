"""Shared across the suite: generated (certified) scenes, made once per test session."""

from __future__ import annotations

import functools

import pytest


@pytest.fixture(scope="session")
def carved_dir(tmp_path_factory):
    """Carved links of the default arm at a coarse sweep step, written once per session."""
    from tentacle.env import carving
    from tentacle.ik import Arm

    out = tmp_path_factory.mktemp("links")
    # carved and covered once per machine (env.carving's disk cache), written out here
    carved = carving.cached_carved_links(Arm(), carving.DEFAULT_HALF_WIDTH_M, 15.0)
    carving.write_carved_links(carved.links, out, carved.covers)
    return out


@functools.cache
def _generated(family: str, seed: int, arm, params: tuple):
    from tentacle import env

    return env.generate(family, seed, arm=arm, **dict(params))


def generated_scene(family: str, seed: int, arm=None, **params):
    """``env.generate(family, seed, arm=arm, **params)``, generated once per session.

    Scenes are frozen, so the tests that take a certified scene as their input share one
    (certification costs seconds per scene); the tests of generation itself call
    ``env.generate``. ``arm=None`` is the default arm, as in ``env.generate``.
    """
    from tentacle.ik import Arm

    return _generated(family, int(seed), arm or Arm(), tuple(sorted(params.items())))


#: The suite's longest test files, longest first (summed ``--durations=0`` of a
#: ``make test`` run: the README's examples 199 s, the installed bench 58 s, ... 25 s).
#: They are collected first, in this order, so that pytest-xdist (``make test``: ``-n 4
#: --dist loadscope``, a module per worker) starts the long ones at once and fills the
#: short ones in around them, instead of leaving one as the run's tail.
LONG_FIRST = ("test_readme.py", "test_bench_installed.py", "test_batch.py",
              "test_execute_safety.py", "test_families.py", "test_degrade.py",
              "test_narrowphase.py", "test_viewer.py", "test_solve.py")


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONG_FIRST.index(name) if name in LONG_FIRST else len(LONG_FIRST)

    items.sort(key=rank)  # stable: the order is kept otherwise
