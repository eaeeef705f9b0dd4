"""The default carved links and covers are carved once per machine: kept on disk beside
numba's cache, keyed on the arm, the settings and the sources, and re-carved when the file
is torn."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle.env import carving
from tentacle.ik import Arm

ARM = Arm()
HW, STEP = carving.DEFAULT_HALF_WIDTH_M, carving.DEFAULT_STEP_DEG


@pytest.fixture
def fresh(monkeypatch):
    """No in-memory copy: every cached_carved_links call goes to the disk cache (or carves)."""
    carving.cached_carved_links.cache_clear()
    yield
    carving.cached_carved_links.cache_clear()


def _same(a, b):
    assert len(a.links) == len(b.links) == 7 and len(a.covers) == len(b.covers) == 7
    for x, y in zip(a.links, b.links):
        assert np.array_equal(x.vertices, y.vertices) and np.array_equal(x.faces, y.faces)
    for x, y in zip(a.covers, b.covers):
        assert x.to_dict() == y.to_dict()


def test_a_second_process_reads_the_links_from_disk(fresh, monkeypatch):
    first = carving.cached_carved_links(ARM, HW, STEP)  # carves, or reads an earlier run's file
    path = carving._disk_cache_file(ARM, HW, STEP)
    assert path is not None and path.is_file()
    carving.cached_carved_links.cache_clear()

    def no_carving(*a, **k):
        raise AssertionError("carved again although the cache holds the links")

    monkeypatch.setattr(carving, "carve_links", no_carving)
    _same(carving.cached_carved_links(ARM, HW, STEP), first)


def test_the_key_follows_the_arm_and_the_settings():
    keys = {carving._disk_cache_file(ARM, HW, STEP), carving._disk_cache_file(ARM, HW, 4.0),
            carving._disk_cache_file(ARM, 0.007, STEP),
            carving._disk_cache_file(Arm(lengths=(0.05,) * 6 + (0.06,)), HW, STEP)}
    assert len(keys) == 4


def test_a_torn_cache_file_is_carved_again(fresh, monkeypatch, tmp_path):
    good = carving.cached_carved_links(ARM, HW, STEP)
    carving.cached_carved_links.cache_clear()
    path = tmp_path / "carved.pickle"
    path.write_bytes(b"\x80\x05torn")
    monkeypatch.setattr(carving, "_disk_cache_file", lambda *a: path)
    calls = []
    monkeypatch.setattr(carving, "carve_links", lambda *a, **k: calls.append(1) or good)
    _same(carving.cached_carved_links(ARM, HW, STEP), good)
    assert calls == [1]
    carving.cached_carved_links.cache_clear()
    monkeypatch.setattr(carving, "carve_links", lambda *a, **k: pytest.fail("carved twice"))
    _same(carving.cached_carved_links(ARM, HW, STEP), good)  # the torn file was replaced
