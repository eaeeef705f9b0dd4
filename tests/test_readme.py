"""README.md is true: every shell and Python block in it runs (issue 16, part 7).

The blocks are taken from the README as it is, whichever sections it has: ``sh``/``bash``
blocks (and unlabelled blocks with a ``tentacle`` command) run line by line, in order, in one
temporary folder holding copies of ``examples/`` and ``benchmarks/configs/``; ``python``
blocks run there too, each in a fresh interpreter; ``yaml`` blocks must parse. ``text``
blocks (synopses, diagrams) are not run. A few commands are rewritten to run here and
quickly (``REWRITES``): the hardware port becomes the simulated bus, the headline benchmark
the smoke one, ``make`` a dry run (the Makefile's targets are this test harness itself), and
the viewer is stopped once it serves.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BIN = Path(sys.executable).parent
SHELL_LANGS = ("sh", "bash", "shell", "console")
# (pattern, replacement) applied to each command line before it runs.
REWRITES = (
    (r"--port /dev/tty\S+", "--port sim"),
    (r"benchmarks/configs/headline\.yaml", "benchmarks/configs/smoke.yaml --seeds 1 --no-progress"),
    (r"^make (\w+)", r"make -n -C {root} \1"),
)
# Exit codes a command may end with: plan reports "valid request, not solved" with 2.
ALLOWED_EXIT = {"tentacle plan": (0, 2)}
TIMEOUT_S = 600


def blocks(text: str) -> list[tuple[str, str]]:
    """``(language, body)`` of every fenced block, in order."""
    return [(m.group(1).strip().lower(), m.group(2))
            for m in re.finditer(r"^```([^\n]*)\n(.*?)^```", text, flags=re.M | re.S)]


def shell_commands(body: str) -> list[str]:
    """The commands of a shell block: continuation lines joined, comments dropped."""
    out, cur = [], ""
    for line in body.splitlines():
        line = line.rstrip()
        if line.endswith("\\"):
            cur += line[:-1] + " "
            continue
        cur += line
        cmd = cur.split(" #")[0].strip() if not cur.lstrip().startswith("#") else ""
        if cmd:
            out.append(cmd)
        cur = ""
    return out


def _is_shell(lang: str, body: str) -> bool:
    if lang in SHELL_LANGS:
        return True
    return lang == "" and any(line.startswith("tentacle ") for line in body.splitlines())


def readme_examples():
    """Every runnable example of the README: ("sh", command) or ("python", code) or ("yaml", text)."""
    found = []
    for lang, body in blocks(README.read_text()):
        if _is_shell(lang, body):
            found += [("sh", c) for c in shell_commands(body)]
        elif lang in ("python", "py"):
            found.append(("python", body))
        elif lang in ("yaml", "yml"):
            found.append(("yaml", body))
    return found


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return _workdir(tmp_path_factory)


def _workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "examples", d / "examples")
    shutil.copytree(ROOT / "benchmarks" / "configs", d / "benchmarks" / "configs")
    (d / "benchmarks" / "results").mkdir()
    return d


def _env(workdir: Path) -> dict:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(BIN), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["TENTACLE_CALIBRATION"] = str(workdir / "calibration.json")
    env["MPLBACKEND"] = "Agg"
    return env


def _rewrite(cmd: str) -> str:
    for pattern, repl in REWRITES:
        cmd = re.sub(pattern, repl.format(root=shlex.quote(str(ROOT))), cmd)
    return cmd


def _run_view(argv, workdir, env) -> tuple[int, str]:
    """The viewer serves until stopped: wait for its address, then stop it."""
    proc = subprocess.Popen(argv, cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    out = ""
    try:
        for line in proc.stdout:
            out += line
            if line.startswith("open http"):
                return 0, out
        return proc.wait(), out
    finally:
        proc.terminate()
        proc.wait(10)


def _run(cmd: str, workdir: Path) -> tuple[int, str]:
    env = _env(workdir)
    argv = shlex.split(_rewrite(cmd))
    if argv[:2] == ["tentacle", "view"]:
        return _run_view(argv, workdir, env)
    p = subprocess.run(argv, cwd=workdir, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    return p.returncode, p.stdout + p.stderr


def test_the_readme_has_examples_of_every_command():
    cmds = [c for kind, c in readme_examples() if kind == "sh"]
    for name in ("ik", "urdf", "scene generate", "scene show", "scene check", "carve", "calibrate",
                 "servo ping", "plan", "execute", "bench", "track", "view", "render"):
        assert any(c.startswith(f"tentacle {name}") for c in cmds), f"no README example of tentacle {name}"
    assert sum(kind == "python" for kind, _ in readme_examples()) >= 4


#: README commands that read no other example's output (nor write one another reads):
#: they run in a second work folder, in a test of their own, so that the two halves of the
#: README run on two pytest-xdist workers. Each of them keeps its README order.
APART = ("tentacle inspect", "tentacle render torus", "tentacle execute torus", "tentacle bench",
         "python -m tentacle.benchmarks.batch", "tentacle track",
         "tentacle plan examples/scenes/pipes-01.yaml", "tentacle execute pipes.json",
         "tentacle view run.csv", "python -m benchmarks.approach_speed")


def _apart(kind: str, example: str) -> bool:
    return kind == "sh" and example.startswith(APART)


def _run_examples(workdir, examples):
    failures = []
    for kind, example in examples:
        if kind == "yaml":
            assert isinstance(yaml.safe_load(example), dict)
            continue
        if kind == "python":
            p = subprocess.run([sys.executable, "-c", example], cwd=workdir, env=_env(workdir),
                               capture_output=True, text=True, timeout=TIMEOUT_S)
            rc, out, what = p.returncode, p.stdout + p.stderr, example.splitlines()[0]
        else:
            rc, out = _run(example, workdir)
            what = example
            missing = [f for f in _outputs(example) if not (workdir / f).exists()]
            if missing:
                failures.append(f"{what!r} did not write {missing}:\n{out[-2000:]}")
        allowed = next((v for k, v in ALLOWED_EXIT.items() if example.startswith(k)), (0,))
        if rc not in allowed:
            failures.append(f"{what!r} exited {rc}:\n{out[-2000:]}")
    assert not failures, "\n\n".join(failures)


class TestEveryReadmeExampleRuns:
    """Every example, in README order, in one work folder (the APART ones excepted)."""

    def test_in_order(self, workdir):
        _run_examples(workdir, [e for e in readme_examples() if not _apart(*e)])


class TestTheIndependentReadmeExamplesRun:
    """The APART examples, in their own work folder (another xdist scope)."""

    def test_in_order(self, tmp_path_factory):
        _run_examples(_workdir(tmp_path_factory), [e for e in readme_examples() if _apart(*e)])


def test_the_split_keeps_every_example():
    ex = readme_examples()
    assert 0 < sum(_apart(*e) for e in ex) < len(ex)
    assert any(c.startswith("tentacle inspect") for k, c in ex if _apart(k, c))


def _outputs(cmd: str) -> list[str]:
    """The files a tentacle command names with -o/--out/--png/--output (not --all's stems)."""
    argv = shlex.split(_rewrite(cmd))
    if argv[:1] != ["tentacle"] or "--all" in argv:
        return []
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in ("-o", "--out", "--png", "--output")]
