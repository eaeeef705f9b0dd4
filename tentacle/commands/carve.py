"""``tentacle carve --out links/``: space-carve the arm's links (paper II-A.2) into STL files."""

from __future__ import annotations


def register(sub) -> None:
    from tentacle.commands.ik import add_arm_arguments

    p = sub.add_parser("carve", help="space-carve the link shapes into STL files",
                       description="Start from a stock block per link, subtract what the "
                       "neighbouring links sweep through their joint ranges, write one STL "
                       "per link and report volumes and masses (ABS, 1.04 g/cm^3).")
    p.add_argument("--out", required=True, help="output folder for l0.stl .. l6.stl")
    p.add_argument("--half-width-mm", type=float, default=8.0,
                   help="half side of each stock block's square section (default 8 mm)")
    p.add_argument("--step-deg", type=float, default=5.0,
                   help="largest angle between sweep poses (default 5 degrees)")
    add_arm_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import env
    from tentacle.commands.ik import arm_from_args

    arm = arm_from_args(args)
    print(f"carving 7 links (stock half-width {args.half_width_mm:g} mm, "
          f"sweep step {args.step_deg:g} deg) ...", flush=True)
    carved = env.carve_links(arm, half_width_m=args.half_width_mm * 1e-3,
                             step_deg=args.step_deg, out_dir=args.out)
    print(f"{'link':<5} {'stock cm^3':>11} {'carved cm^3':>12} {'mass g':>8}  file")
    for link, path in zip(carved.links, carved.files):
        print(f"{link.name:<5} {link.stock_volume_m3 * 1e6:>11.2f} {link.volume_m3 * 1e6:>12.2f} "
              f"{link.mass_kg * 1e3:>8.2f}  {path}")
    print(f"total mass {carved.total_mass_kg * 1e3:.1f} g (ABS {carved.density_kg_m3:g} kg/m^3)")
    return 0
