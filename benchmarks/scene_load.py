"""What loading a scene costs every command, before and after issue 22 item 2, side by side.

Run: ``python -m benchmarks.scene_load [--repeats 20] [--out FILE.csv] [SCENE.yaml ...]``
(default every scene of ``examples/scenes``). One row per (scene, way, repeat):

- ``before``: what ``Scene.load`` did until issue 22: PyYAML's pure-Python safe loader, the
  data checks, then every witness certified with a checker of the default arm built for it
  (paid by every command, whatever arm it was given);
- ``after``: ``Scene.load`` now: libyaml's safe loader and the data checks only;
- ``certify``: ``env.check_witnesses`` with a checker the caller already has (what
  ``tentacle scene check`` adds on top, with its own arm).

Kernels are loaded before timing (a warm cache and process). The 1-minute load average is
written beside every row: the machine is shared.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import yaml

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenes"


def _before(path: Path, arm):
    from tentacle import env

    scene = env.Scene.from_dict(yaml.safe_load(path.read_text()), source=str(path),
                                base_dir=path.parent)
    env.check_witnesses(scene, env.CollisionChecker(scene, arm))
    return scene


def _rows(path: Path, repeats: int):
    from tentacle import env, ik

    arm = ik.Arm()
    checker = env.CollisionChecker(env.Scene.load(path), arm)  # loads the kernels
    ways = {"before": lambda: _before(path, arm), "after": lambda: env.Scene.load(path),
            "certify": lambda: env.check_witnesses(checker.scene, checker)}
    for k in range(repeats):
        for way, fn in ways.items():
            t0 = time.perf_counter()
            fn()
            yield {"scene": path.name, "way": way, "repeat": k,
                   "time_ms": 1e3 * (time.perf_counter() - t0),
                   "witnesses": sum(t.witness is not None for t in checker.scene.targets),
                   "load_avg_1min": os.getloadavg()[0]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.scene_load", description=__doc__.split("\n")[0])
    p.add_argument("scenes", nargs="*", type=Path, help="scene files (default examples/scenes/*.yaml)")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--out", type=Path, help="CSV file (default stdout)")
    args = p.parse_args(argv)
    scenes = args.scenes or sorted(EXAMPLES.glob("*.yaml"))
    out = open(args.out, "w", newline="") if args.out else sys.stdout
    try:
        w = None
        for path in scenes:
            for row in _rows(path, args.repeats):
                if w is None:
                    w = csv.DictWriter(out, fieldnames=list(row))
                    w.writeheader()
                w.writerow({k: f"{v:.3f}" if isinstance(v, float) else v for k, v in row.items()})
    finally:
        if args.out:
            out.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
