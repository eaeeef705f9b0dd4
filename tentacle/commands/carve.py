"""``tentacle carve --out links/``: space-carve the arm's links (paper II-A.2) into STL files,
with the capsule cover of each (``cover.json``) the compiled checker certifies carved edges on."""

from __future__ import annotations

from tentacle.commands.args import CommandInputError, number, output_folder

# The carving step's lower bound: the sweep of each joint is cut into range/step hulls, so the
# work grows as 1/step (14 s at 0.5 deg under a load of 4.5; 0.001 deg would take hours) for no
# visible change (the carved surface lies at most the arc bulge, r (1 - cos(step/2)), 2 um at
# 0.5 deg, outside the exact sweep).
STEP_DEG_RANGE = (0.5, 45.0)
HALF_WIDTH_MM_RANGE = (1.0, 20.0)


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser("carve", help="space-carve the link shapes into STL files",
                       description="Start from a stock block per link, subtract what the "
                       "neighbouring links sweep through their joint ranges, write one STL "
                       "per link and report volumes and masses (ABS, 1.04 g/cm^3). Each link "
                       "is also covered by capsules proven to contain it (at most 0.8 mm "
                       "outside it), written to cover.json with the STLs' hashes: the "
                       "compiled checker certifies carved edges on them.")
    p.add_argument("--out", type=output_folder, required=True, help="output folder for l0.stl .. l6.stl")
    p.add_argument("--half-width-mm", type=number(*HALF_WIDTH_MM_RANGE, unit="mm"), default=8.0,
                   help="half side of each stock block's square section, [1, 20] mm (default 8 mm)")
    p.add_argument("--step-deg", type=number(*STEP_DEG_RANGE, unit="degrees"), default=5.0,
                   help="largest angle between sweep poses, [0.5, 45] degrees (default 5)")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle.commands.ik import arm_from_args
    from tentacle.env.carving import cached_carved_links

    arm = arm_from_args(args)
    print(f"carving 7 links (stock half-width {args.half_width_mm:g} mm, "
          f"sweep step {args.step_deg:g} deg) ...", flush=True)
    try:
        # carved and covered once per machine and settings (env.carving's disk cache)
        carved = cached_carved_links(arm, args.half_width_mm * 1e-3, float(args.step_deg))
    except ValueError as exc:  # env.carving's "carved away entirely": the stock is too thick
        raise CommandInputError(f"--half-width-mm {args.half_width_mm:g}: {exc}") from exc
    carved = _written(carved, args.out)
    print(f"{'link':<5} {'stock cm^3':>11} {'carved cm^3':>12} {'mass g':>8} {'capsules':>9} "
          f"{'excess mm':>10}  file")
    for link, cover, path in zip(carved.links, carved.covers, carved.files):
        print(f"{link.name:<5} {link.stock_volume_m3 * 1e6:>11.2f} {link.volume_m3 * 1e6:>12.2f} "
              f"{link.mass_kg * 1e3:>8.2f} {len(cover.radii):>9d} {cover.excess_m * 1e3:>10.3f}  "
              f"{path}")
    print(f"cover: {carved.files[-1]} (each link inside its capsules, proven)")
    print(f"total mass {carved.total_mass_kg * 1e3:.1f} g (ABS {carved.density_kg_m3:g} kg/m^3)")
    return 0


def _written(carved, out_dir):
    """Write the STL files (into a temporary folder first: a failure leaves none behind)."""
    import dataclasses
    import os
    import shutil
    import tempfile
    from pathlib import Path

    from tentacle.env.carving import write_carved_links

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".carve-", dir=out))
    try:
        names = [Path(f).name for f in write_carved_links(carved.links, tmp, carved.covers)]
        for name in names:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dataclasses.replace(carved, files=tuple(str(out / n) for n in names))
