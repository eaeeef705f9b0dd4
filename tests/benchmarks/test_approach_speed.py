"""benchmarks/approach_speed.py: its summary counts, intervals and line errors (issue 23)."""

import numpy as np
import pytest

from tentacle import ik
from tentacle.benchmarks import approach_speed as bench
from tentacle.benchmarks.batch.summary import wilson_interval
from tentacle.planner import approach as ap
from tests.planner.fakes import BoxChecker

ARM = ik.Arm()


def _row(strategy, seed, solved, solve_s, exact_s, line_mm=""):
    row = {c: "" for c in bench.COLUMNS}
    row.update(family="cavity", seed=seed, strategy=strategy, time_limit_s=0.1, solved=solved,
               solve_s=solve_s)
    if solved:
        row.update(duration_exact_s=exact_s, duration_blended_s=exact_s * 0.8)
    if line_mm != "":
        row.update(line_error_mm=line_mm, direction_error_deg=0.0, timed_line_error_mm=line_mm / 2,
                   timed_direction_error_deg=0.0)
    return row


def test_the_summary_gives_counts_intervals_medians_and_the_extra_duration():
    rows = [_row("all-ranges", 1, 1, 0.020, 2.0), _row("all-ranges", 2, 0, 0.1, 0),
            _row("approach", 1, 1, 0.004, 2.5, 0.03), _row("approach", 2, 1, 0.008, 3.0, 0.2)]
    header, base, appr = bench.summary(rows)
    assert "solved" in header and "line mm" in header
    lo, hi = wilson_interval(2, 2)
    assert f"2/2   [{lo * 100:5.1f}, {hi * 100:5.1f}]" in appr and "1/2" in base
    fields = appr.split("]")[1].split()  # solve ms, exact s, blended s, extra s, line mm, ...
    assert float(fields[0]) == pytest.approx(6.0)  # median solve ms of the solved queries
    assert float(fields[1]) == pytest.approx(2.75)
    assert float(fields[3]) == pytest.approx(0.5)  # extra exact s on the query both solved
    assert float(fields[4]) == pytest.approx(0.2)  # worst line error, mm
    assert np.isnan(float(base.split("]")[1].split()[4]))  # all-ranges has no approach


class _Result:
    def __init__(self, path, ikr):
        self.path, self.ik_result = path, ikr


def test_line_errors_measure_the_path_and_the_timed_trajectory():
    from tentacle.driver import time_parameterize
    from tentacle.driver.limits import JointLimits

    p, d = ARM.fk(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    ikr = ik.solve(ARM, p, d)
    found, _ = ap.find_approaches(ikr, ARM, BoxChecker(ARM), 0.03, 0.005, 0.01)
    tr = found.traces[0]
    path = np.vstack([np.zeros(6), tr.path])
    traj = time_parameterize(path, JointLimits.from_servos(ARM), "exact", approach_start_index=1)
    e = bench.line_errors(_Result(path, ikr), ARM, traj, 1)
    assert 0 <= e["line_error_mm"] <= 0.5 and 0 <= e["timed_line_error_mm"] <= 0.5
    assert e["direction_error_deg"] <= 0.5 and e["timed_direction_error_deg"] <= 0.5
    # the whole path from the start is far off the line: the measure sees it
    off = bench.line_errors(_Result(path, ikr), ARM, traj, 0)
    assert off["line_error_mm"] > 1.0
