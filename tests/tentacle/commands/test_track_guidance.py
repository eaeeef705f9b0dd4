"""``tentacle track`` prints guidance only when it changes by more than a few mm or degrees,
or when the level changes (issue 16: no line every cycle)."""

from __future__ import annotations

import numpy as np

from tentacle.driver import RECORD_DTYPE
from tentacle.commands.track import GUIDANCE_CHANGE_DEG, GUIDANCE_CHANGE_M, _Guidance


def _rec(t, level, g):
    r = np.zeros((), dtype=RECORD_DTYPE)
    r["time_s"], r["level"], r["guidance_m"] = t, level, g
    return r


def _lines(records, capsys):
    show = _Guidance()
    for r in records:
        show(r)
    return capsys.readouterr().out.splitlines()


def test_steady_guidance_is_printed_once(capsys):
    rng = np.random.default_rng(0)
    g0 = np.array([0.04, 0.0, 0.0])
    recs = [_rec(0.005 * k, 4, g0 + rng.uniform(-1, 1, 3) * 0.2 * GUIDANCE_CHANGE_M / np.sqrt(3))
            for k in range(2000)]  # 10 s at 200 Hz of jitter well under the thresholds
    lines = _lines(recs, capsys)
    assert len(lines) == 1 and "level 4: move the base 4.0 cm toward +x" in lines[0]


def test_changes_beyond_the_thresholds_and_level_changes_are_printed(capsys):
    g = np.array([0.04, 0.0, 0.0])
    turn = np.radians(2 * GUIDANCE_CHANGE_DEG)
    turned = 0.04 * np.array([np.cos(turn), np.sin(turn), 0.0])
    recs = [
        _rec(0.0, 5, np.zeros(3)),                        # nothing to say at level 5
        _rec(0.1, 4, g),                                   # 1: level drops
        _rec(0.2, 4, g * 1.05),                            # 2 mm longer: quiet
        _rec(0.3, 4, g + [2 * GUIDANCE_CHANGE_M, 0, 0]),   # 2: 10 mm longer
        _rec(0.4, 4, turned),                              # 3: direction turned by 10 deg
        _rec(0.5, 3, turned),                              # 4: same advice, new level
        _rec(0.6, 5, np.zeros(3)),                         # 5: back at level 5
        _rec(0.7, 5, np.zeros(3)),                         # quiet
    ]
    lines = _lines(recs, capsys)
    assert len(lines) == 5, lines
    assert "level 4" in lines[0] and "level 4" in lines[1] and "5.0 cm" in lines[1]
    assert "level 3" in lines[3] and lines[4].endswith("back at level 5")
