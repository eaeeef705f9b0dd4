"""``tentacle calibrate``: record the encoder offsets with the arm held at its zero pose (paper II-B)."""

from __future__ import annotations

from tentacle.commands.args import output_file
from tentacle.commands.servo import add_bus_arguments, open_bus


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="store the encoder offsets at the arm's zero pose (redo after re-tensioning the cables)",
    )
    add_bus_arguments(p)
    p.add_argument("--output", type=output_file(".json"), default=None, help="calibration file (default $TENTACLE_CALIBRATION or "
                   "~/.config/tentacle/calibration.json)")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from tentacle.driver import calibrate, default_calibration_path

    out = args.output or default_calibration_path()
    with open_bus(args) as (bus, _sim):
        bus.connect()
        cal = calibrate(bus)
    path = cal.save(out)
    print("offsets at the zero pose (servo: deg, ticks from 2048):")
    for sid, off in zip(cal.servo_ids, cal.offsets_rad):
        print(f"  {sid}: {np.degrees(off):+8.3f} deg  {round(off / (2 * np.pi) * 4096):+5d}")
    print(f"saved {path}")
    return 0
