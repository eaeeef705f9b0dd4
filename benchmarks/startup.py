"""Start-up of each command in fresh processes, with ``-X importtime`` evidence (issue 22.5).

Each trial runs one command through the installed entry point's ``main`` in a fresh
interpreter (warm numba cache), and one more run with ``-X importtime`` says what the
imports cost and which optional heavy packages were imported at all (none should be:
trimesh for a primitive scene, matplotlib without a picture, dask outside bench, viser
outside view). One flat row per trial, units in the column names.

    python -m benchmarks.startup                 # 5 trials per command
    python -m benchmarks.startup --quick         # 1 trial per command
    python -m benchmarks.startup --out startup.csv
    python -m benchmarks.startup --mesh-scene DIR/scene.yaml   # plan-mesh on that scene
    python -m benchmarks.startup --commands plan plan-mesh --baseline ../old-checkout
    python -m benchmarks.startup --commands ik plan --cold 2   # also 2 cold-cache trials each

``plan-mesh`` plans in the mesh twin of clutter-01 (every primitive written as an STL of
its shape; :func:`tentacle.benchmarks.planning_speed.as_meshes`), made in the scratch folder unless
``--mesh-scene`` names one. ``--write-mesh-scene DIR`` only writes that twin, so that a
tree from before a change can be timed on the same files. ``--baseline TREE`` times another
checkout (its ``.venv``) trial by trial beside this one, as issue 21's start-up on a mesh
scene before and after the compiled mesh checker. ``--cold N`` adds N trials per command
with an empty numba cache: the cache files of ``ik/`` and ``env/`` are moved aside for the
trial (what it compiles is thrown away) and put back after it.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "examples" / "scenes" / "clutter-01.yaml"  # primitives only

#: command name -> argv of ``tentacle`` ({out} is a scratch folder)
COMMANDS = {
    "ik": ["ik", "0.12", "0.10", "0.08", "0", "0", "1"],
    "plan": ["plan", str(SCENE), "--target", "t0", "--seed", "0", "--out", "{out}/plan.json"],
    "plan-mesh": ["plan", "{mesh}", "--target", "t0", "--seed", "0", "--out", "{out}/plan-mesh.json"],
    "scene-check": ["scene", "check", str(SCENE)],
    "warmup": ["warmup"],
}
#: modules whose cumulative import time is reported (missing: not imported)
MODULES = ("numba", "scipy.linalg", "ompl", "fcl", "trimesh", "matplotlib", "dask", "distributed", "viser")
_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)$")


@dataclass(frozen=True)
class Tree:
    """The checkout whose ``tentacle`` a trial runs: its venv's interpreter, run in its folder
    (so that its own ``tentacle/`` folder, not another tree's, is the one imported)."""

    label: str
    python: str
    cwd: Path


THIS = Tree("this", sys.executable, ROOT)


def baseline_tree(path: Path) -> Tree:
    python = path / ".venv" / "bin" / "python"
    if not python.is_file():
        raise SystemExit(f"--baseline {path}: no {python}; run make .venv/.installed-stamp there")
    return Tree("baseline", str(python), path.resolve())


def _argv(name: str, out: str, mesh: str = "", python: str = sys.executable) -> list[str]:
    code = "import sys; from tentacle.cli import main; sys.exit(main(sys.argv[1:]))"
    return [python, "-c", code] + [a.format(out=out, mesh=mesh) for a in COMMANDS[name]]


def write_mesh_scene(folder: Path) -> Path:
    """Write clutter-01's mesh twin (YAML + one STL per object) into ``folder``."""
    import trimesh

    from tentacle import env
    from tentacle.benchmarks.planning_speed import as_meshes

    folder.mkdir(parents=True, exist_ok=True)
    twin = as_meshes(env.Scene.load(SCENE))
    for o in twin.objects:
        trimesh.Trimesh(o.vertices, o.faces, process=False).export(folder / o.file)
    path = folder / "clutter-01-meshes.yaml"
    twin.save(path)
    return path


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


#: Folders of a tree that hold its numba cache (``core.jitcache``: beside each kernel group).
CACHE_FOLDERS = ("ik/__pycache__", "env/__pycache__")


@contextlib.contextmanager
def cold_cache(tree: Tree):
    """The tree's numba cache files moved aside while the block runs, then put back (what
    the block compiled is removed)."""
    aside = Path(tempfile.mkdtemp(prefix="nbcache-"))
    moved = []
    try:
        for folder in CACHE_FOLDERS:
            for f in (tree.cwd / folder).glob("*.nb[ic]"):
                target = aside / f"{len(moved)}-{f.name}"
                shutil.move(f, target)
                moved.append((f, target))
        yield
    finally:
        for folder in CACHE_FOLDERS:
            for f in (tree.cwd / folder).glob("*.nb[ic]"):
                f.unlink()
        for f, target in moved:
            shutil.move(target, f)
        shutil.rmtree(aside, ignore_errors=True)


def trial(tree: Tree, name: str, out: str, mesh: str) -> dict:
    t0 = time.perf_counter()
    r = subprocess.run(_argv(name, out, mesh, tree.python), capture_output=True, text=True,
                       cwd=tree.cwd)
    wall = time.perf_counter() - t0
    return {"tree": tree.label, "command": name, "cache": "warm", "exit_code": r.returncode,
            "wall_s": round(wall, 4)}


def cold_trial(tree: Tree, name: str, out: str, mesh: str) -> dict:
    with cold_cache(tree):
        return dict(trial(tree, name, out, mesh), cache="cold")


def evidence(tree: Tree, name: str, out: str, mesh: str) -> dict:
    argv = _argv(name, out, mesh, tree.python)
    r = subprocess.run([argv[0], "-X", "importtime"] + argv[1:], capture_output=True, text=True,
                       cwd=tree.cwd)
    times, total = import_times(r.stderr)
    row = {"tree": tree.label, "command": name, "imports_total_s": round(total, 4)}
    for m in MODULES:
        row[_column(m)] = round(times[m], 4) if m in times else ""
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one trial per command")
    ap.add_argument("--out", type=Path, help="CSV of the trials (default: print only)")
    ap.add_argument("--commands", nargs="+", choices=list(COMMANDS), default=list(COMMANDS))
    ap.add_argument("--mesh-scene", type=Path, help="scene of plan-mesh (default: made anew)")
    ap.add_argument("--write-mesh-scene", type=Path, metavar="DIR",
                    help="only write clutter-01's mesh twin into DIR and exit")
    ap.add_argument("--baseline", type=Path, metavar="TREE",
                    help="also time another checkout (with its .venv), trial by trial beside this one")
    ap.add_argument("--cold", type=int, default=0, metavar="N",
                    help="also N trials per command with an empty numba cache (default 0)")
    args = ap.parse_args(argv)
    if args.write_mesh_scene:
        print(write_mesh_scene(args.write_mesh_scene))
        return 0
    trees = [THIS] + ([baseline_tree(args.baseline)] if args.baseline else [])
    n = 1 if args.quick else args.trials
    rows, ev = [], []
    with tempfile.TemporaryDirectory() as tmp:
        mesh = ""
        if "plan-mesh" in args.commands:
            mesh = str((args.mesh_scene or write_mesh_scene(Path(tmp) / "meshes")).resolve())
        for tree in trees:  # warm each tree's cache: one untimed run of every command
            for name in args.commands:
                trial(tree, name, tmp, mesh)
        for k in range(n):
            for name in args.commands:  # commands and trees alternate: load drifts hit all alike
                rows += [dict(trial(tree, name, tmp, mesh), trial_index=k) for tree in trees]
        for k in range(args.cold):
            for name in args.commands:
                rows += [dict(cold_trial(tree, name, tmp, mesh), trial_index=k) for tree in trees]
        ev = [evidence(tree, name, tmp, mesh) for name in args.commands for tree in trees]
    for e in ev:
        for cache in ("warm", "cold"):
            mine = [r for r in rows if (r["tree"], r["command"], r["cache"]) == (e["tree"], e["command"], cache)]
            if mine:
                _print_summary(e, mine, cache)
    if args.out:
        fields = ["tree", "command", "cache", "trial_index", "exit_code", "wall_s"]
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields + list(ev[0].keys())[2:])
            w.writeheader()
            for r in rows:
                e = next(e for e in ev if (e["tree"], e["command"]) == (r["tree"], r["command"]))
                w.writerow({**r, **e})
    return 0


def _print_summary(e: dict, rows: list[dict], cache: str) -> None:
    walls = sorted(r["wall_s"] for r in rows)
    codes = sorted({r["exit_code"] for r in rows})
    heavy = ", ".join(f"{m} {e[_column(m)]:.2f}s" for m in MODULES if e[_column(m)] != "")
    print(f"{e['tree']:8s} {e['command']:12s} {cache} wall {walls[0]:.2f}-{walls[-1]:.2f} s, median "
          f"{statistics.median(walls):.2f} s (exit {codes}); imports {e['imports_total_s']:.2f} s: {heavy}")


def _column(module: str) -> str:
    return f"import_{module.replace('.', '_')}_s"


if __name__ == "__main__":
    sys.exit(main())
