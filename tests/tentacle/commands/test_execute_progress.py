"""``tentacle execute``'s progress: one rewritten line on a TTY, plain periodic lines otherwise."""

from __future__ import annotations

import io

from tentacle.driver import ExecutionProgress
from tentacle.commands.execute import PROGRESS_PERIOD_S, _Progress


class _TTY(io.StringIO):
    def isatty(self):
        return True


def _feed(stream, n=101, duration=10.0):
    show = _Progress(stream)
    for k in range(n):
        t = duration * k / (n - 1)
        show(ExecutionProgress("trajectory", t, duration, min(int(t // 2.5), 3), 4, 0.001 * k))
    show.done()
    return stream.getvalue()


def test_plain_lines_once_a_second_and_at_the_end():
    out = _feed(io.StringIO())
    lines = out.splitlines()
    times = [float(line.split()[2].split("/")[0]) for line in lines]
    assert times[0] == 0.0 and times[-1] == 10.0
    assert len(lines) == int(10.0 / PROGRESS_PERIOD_S) + 1
    assert "segment 4/4" in lines[-1] and "tracking error" in lines[-1] and "\r" not in out


def test_a_tty_gets_one_rewritten_line():
    out = _feed(_TTY())
    assert out.count("\r") == 101 and out.count("\n") == 1 and out.endswith("\n")
    assert "10.00/10.00 s  segment 4/4" in out.split("\r")[-1]
