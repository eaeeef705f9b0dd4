"""Start-up of each command in fresh processes, with ``-X importtime`` evidence (issue 22.5).

Each trial runs one command through the installed entry point's ``main`` in a fresh
interpreter (warm numba cache), and one more run with ``-X importtime`` says what the
imports cost and which optional heavy packages were imported at all (none should be:
trimesh for a primitive scene, matplotlib without a picture, dask outside bench, viser
outside view). One flat row per trial, units in the column names.

    python -m benchmarks.startup                 # 5 trials per command
    python -m benchmarks.startup --quick         # 1 trial per command
    python -m benchmarks.startup --out startup.csv
"""

from __future__ import annotations

import argparse
import csv
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "examples" / "scenes" / "clutter-01.yaml"  # primitives only

#: command name -> argv of ``tentacle`` ({out} is a scratch folder)
COMMANDS = {
    "ik": ["ik", "0.12", "0.10", "0.08", "0", "0", "1"],
    "plan": ["plan", str(SCENE), "--target", "t0", "--seed", "0", "--out", "{out}/plan.json"],
    "scene-check": ["scene", "check", str(SCENE)],
    "warmup": ["warmup"],
}
#: modules whose cumulative import time is reported (missing: not imported)
MODULES = ("numba", "scipy.linalg", "ompl", "fcl", "trimesh", "matplotlib", "dask", "distributed", "viser")
_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)$")


def _argv(name: str, out: str) -> list[str]:
    code = "import sys; from tentacle.cli import main; sys.exit(main(sys.argv[1:]))"
    return [sys.executable, "-c", code] + [a.format(out=out) for a in COMMANDS[name]]


def import_times(stderr: str) -> tuple[dict[str, float], float]:
    """Cumulative import time (s) of each module in ``-X importtime`` output, and the total
    of the outermost imports (those numba makes lazily at its first kernel included)."""
    out: dict[str, float] = {}
    total = 0.0
    for line in stderr.splitlines():
        m = _LINE.match(line)
        if m:
            name, cumulative_s = m.group(4), int(m.group(2)) * 1e-6
            out[name] = max(out.get(name, 0.0), cumulative_s)
            if len(m.group(3)) == 1:  # one space: an outermost import
                total += cumulative_s
    return out, total


def trial(name: str, out: str) -> dict:
    t0 = time.perf_counter()
    r = subprocess.run(_argv(name, out), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    return {"command": name, "exit_code": r.returncode, "wall_s": round(wall, 4)}


def evidence(name: str, out: str) -> dict:
    r = subprocess.run([sys.executable, "-X", "importtime"] + _argv(name, out)[1:],
                       capture_output=True, text=True)
    times, total = import_times(r.stderr)
    row = {"command": name, "imports_total_s": round(total, 4)}
    for m in MODULES:
        row[f"import_{m.replace('.', '_')}_s"] = round(times[m], 4) if m in times else ""
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one trial per command")
    ap.add_argument("--out", type=Path, help="CSV of the trials (default: print only)")
    args = ap.parse_args(argv)
    n = 1 if args.quick else args.trials
    rows, ev = [], []
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(_argv("warmup", tmp), capture_output=True, check=True)  # warm cache
        for k in range(n):
            for name in COMMANDS:  # commands alternate, so load drifts hit all alike
                rows.append(dict(trial(name, tmp), trial_index=k))
        ev = [evidence(name, tmp) for name in COMMANDS]
    for name in COMMANDS:
        walls = sorted(r["wall_s"] for r in rows if r["command"] == name)
        codes = {r["exit_code"] for r in rows if r["command"] == name}
        e = next(r for r in ev if r["command"] == name)
        heavy = ", ".join(f"{m} {e[f'import_{m.replace(chr(46), chr(95))}_s']:.2f}s" for m in MODULES
                          if e[f"import_{m.replace('.', '_')}_s"] != "")
        print(f"{name:12s} wall {walls[0]:.2f}-{walls[-1]:.2f} s (exit {sorted(codes)}); "
              f"imports {e['imports_total_s']:.2f} s: {heavy}")
    if args.out:
        fields = ["command", "trial_index", "exit_code", "wall_s"]
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields + list(ev[0].keys())[1:])
            w.writeheader()
            for r in rows:
                w.writerow({**r, **next(e for e in ev if e["command"] == r["command"])})
    return 0


if __name__ == "__main__":
    sys.exit(main())
