"""``tentacle servo ping|release``: talk to the six servos directly; also the bus options shared by
``execute`` and ``calibrate`` (``--port sim`` starts a simulated bus in a child process)."""

from __future__ import annotations

import contextlib

from tentacle.commands.args import baud, servo_ids


def add_bus_arguments(p) -> None:
    """The options that say which bus to talk to."""
    p.add_argument("--port", required=True, help="serial device, or 'sim' for the simulated bus")
    p.add_argument("--protocol", type=int, choices=(1, 2), default=2, help="Dynamixel protocol (default 2)")
    p.add_argument("--baud", type=baud, default=1_000_000, help="baud rate (default 1000000)")
    p.add_argument("--ids", type=servo_ids, default=(1, 2, 3, 4, 5, 6),
                   help="servo ids of joints 1-6 (default 1,2,3,4,5,6)")


@contextlib.contextmanager
def open_bus(args, sim_start=None):
    """Yield ``(bus, sim)``: an opened ``ServoBus`` and the ``SimulatedBus`` behind it (or None).

    ``sim_start`` (6 joint angles, radians) is where a simulated arm starts (default: its zero pose).
    """
    from tentacle.driver import ServoBus, ServoBusConfig, SimulatedBus, SimulatedBusConfig, ticks_at_pose

    ids = args.ids
    sim = None
    port = args.port
    if port == "sim":
        config = SimulatedBusConfig(protocol=args.protocol, ids=ids)
        if sim_start is not None:
            config = SimulatedBusConfig(protocol=args.protocol, ids=ids, initial_ticks=ticks_at_pose(sim_start))
        sim = SimulatedBus(config).start()
        port = sim.port
        print(f"simulated bus (protocol {args.protocol}) on {port}")
    try:
        bus = ServoBus(ServoBusConfig(port=port, protocol=args.protocol, baud=args.baud, ids=ids))
        with bus:
            yield bus, sim
    finally:
        if sim is not None:
            sim.close()


def register(subparsers) -> None:
    p = subparsers.add_parser("servo", help="ping the servos or release their torque")
    p.add_argument("action", choices=("ping", "release"), help="ping: list the servos; release: torque off")
    add_bus_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from tentacle.driver import angle_from_ticks

    with open_bus(args) as (bus, _sim):
        if args.action == "release":
            failed = bus.release()
            print("torque off" + (f"; no answer from servos {failed}" if failed else " on all servos"))
            return 2 if failed else 0
        found = bus.scan()
        missing = [i for i, m in found.items() if m is None]
        print(f"{'id':>3} {'model':>6} {'ticks':>7} {'motor deg':>10}")
        for i, model in found.items():
            if model is None:
                print(f"{i:>3} {'--':>6}  no reply")
                continue
            size = bus.table.present_position_size
            ticks = bus._read(i, bus.table.present_position, size, "present position")
            from tentacle.driver.control_table import to_signed

            t = to_signed(ticks, size)
            print(f"{i:>3} {model:>6} {t:>7} {float(np.degrees(angle_from_ticks(t))):>10.2f}")
        if missing:
            print(f"servo(s) {missing} did not answer")
            return 2
        return 0
