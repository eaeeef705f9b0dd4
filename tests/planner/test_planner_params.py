"""OMPL planner parameters out of their domain are refused by name (issue 22 item 8:
``--param range=-1`` was accepted, and OMPL silently read it as "automatic")."""

from __future__ import annotations

import math

import pytest
from ompl import base as ob

from tentacle.planner import ompl_setup as om
from tentacle.planner.errors import PlannerInputError

# AORRTC declares no parameter, and one destroyed before setup() crashes the process.
NAMES = [n for n in om.PLANNERS if n != "AORRTC"]


@pytest.fixture(scope="module")
def si():
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: True)
    si.setup()
    return si


@pytest.fixture(scope="module")
def declared(si):
    """planner name -> {declared parameter: default text}."""
    return {n: om.declared_parameters(om.PLANNERS[n].factory(si)) for n in NAMES}


def _cases():
    """(planner, parameter, bad value) for every bounded parameter a planner declares."""
    out = []
    for key, (lo, hi, lo_open) in om.PARAM_BOUNDS.items():
        out.append((key, lo if lo_open else lo - (1.0 if lo >= 1 else 0.5)))
        if math.isfinite(hi):
            out.append((key, hi + 0.5))
        out.append((key, math.nan))
    return out


def test_every_bounded_parameter_is_declared_by_some_planner(declared):
    names = set().union(*declared.values())
    assert set(om.PARAM_BOUNDS) <= names, set(om.PARAM_BOUNDS) - names


@pytest.mark.parametrize("key, bad", _cases())
def test_values_outside_the_domain_are_refused(si, declared, key, bad):
    for name in [n for n in NAMES if key in declared[n]]:
        planner = om.PLANNERS[name].factory(si)
        with pytest.raises(PlannerInputError, match=f"planner {name}: {key} must be a finite number"):
            om.set_planner_parameters(planner, name, {key: bad})
        with pytest.raises(PlannerInputError, match=key):  # as text too (a config file's value)
            om.set_planner_parameters(planner, name, {key: str(bad)})
        assert om.declared_parameters(planner)[key] == declared[name][key]  # nothing was set


@pytest.mark.parametrize("key", sorted(om.PARAM_BOUNDS))
def test_values_at_the_bounds_are_set(si, declared, key):
    lo, hi, lo_open = om.PARAM_BOUNDS[key]
    lo = lo + 0.01 if lo_open else lo
    for name in [n for n in NAMES if key in declared[n]]:
        for v in (lo, hi if math.isfinite(hi) else lo + 10):
            planner = om.PLANNERS[name].factory(si)
            om.set_planner_parameters(planner, name, {key: v})
            assert float(om.declared_parameters(planner)[key]) == pytest.approx(v, rel=1e-6, abs=1e-9)

