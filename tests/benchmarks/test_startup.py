"""benchmarks/startup.py reads ``-X importtime`` output right."""

import subprocess
import sys

import pytest

from tentacle.benchmarks.startup import import_times

SAMPLE = """import time: self [us] | cumulative | imported package
import time:       100 |        100 |   json.decoder
import time:       200 |        300 | json
import time:        50 |         50 |     b.c
import time:        70 |        120 |   b
import time:       400 |        520 | a
"""


def test_outermost_imports_are_totalled_and_each_module_is_found():
    times, total = import_times(SAMPLE)
    assert total == pytest.approx((300 + 520) * 1e-6, rel=1e-12)
    assert times["b"] == pytest.approx(120e-6, rel=1e-12) and "missing" not in times
    assert times["json.decoder"] == pytest.approx(100e-6, rel=1e-12)


def test_it_reads_a_real_interpreter_output():
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", "import json"], capture_output=True,
                       text=True, check=True)
    times, total = import_times(r.stderr)
    assert "json" in times and 0.0 < times["json"] <= total
