"""Shared across the suite: generated (certified) scenes, made once per test session."""

from __future__ import annotations

import functools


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
