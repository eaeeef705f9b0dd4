"""``tentacle track SCENE.yaml --target NAME``: hold the tool on a target while the base moves
(a recorded or synthetic hand), print the guidance live and a summary at the end."""

from __future__ import annotations

import math

from tentacle.commands.args import (
    CommandInputError,
    baud,
    duration_s,
    output_file,
    rate_hz,
    seed,
    servo_ids,
    tcp_port,
)

# Guidance is printed again only when it changes by more than this (or the level changes).
GUIDANCE_CHANGE_M = 0.005
GUIDANCE_CHANGE_DEG = 5.0
SYNTHETIC_DURATION_S = 10.0
# Every cycle keeps a record (about 300 bytes): one hour at the default 200 Hz, ~220 MB.
MAX_CYCLES = 720_000


def register(subparsers) -> None:
    p = subparsers.add_parser("track", help="track a target with the arm while the base moves in the hand")
    p.add_argument("scene", help="scene YAML file")
    p.add_argument("--target", required=True, help="name of the scene target to hold")
    p.add_argument("--motion", default="synthetic",
                   help="base motion: a CSV (time_s,x_m,y_m,z_m[,roll_rad,pitch_rad,yaw_rad]) or "
                        "'synthetic' (default)")
    p.add_argument("--seed", type=seed, default=1, help="seed of the synthetic hand, >= 0 (default 1)")
    p.add_argument("--duration", type=duration_s, default=None,
                   help="seconds to track, (0, 3600] (default 10 for synthetic, the file's span for a CSV)")
    p.add_argument("--rate", type=rate_hz, default=200.0, help="control rate in Hz, (0, 1000] (default 200)")
    p.add_argument("--port", default=None,
                   help="servo bus: a serial device or 'sim'; without it the loop runs in simulated time")
    p.add_argument("--protocol", type=int, choices=(1, 2), default=2, help="Dynamixel protocol (default 2)")
    p.add_argument("--baud", type=baud, default=1_000_000, help="baud rate (default 1000000)")
    p.add_argument("--ids", type=servo_ids, default=(1, 2, 3, 4, 5, 6),
                   help="servo ids of joints 1-6 (default 1,2,3,4,5,6)")
    p.add_argument("--calibration", default=None, help="calibration file (default: the one `tentacle "
                   "calibrate` writes; with --port sim the simulated arm is calibrated at power-up)")
    p.add_argument("--no-collisions", action="store_true", help="do not check the targets for collisions")
    p.add_argument("--out", type=output_file(".csv"), default=None, help="write every cycle's record to this CSV")
    p.add_argument("--png", type=output_file(".png"), default=None,
                   help="plot the error, the level and the guidance over time")
    p.add_argument("--view", type=tcp_port, default=None, metavar="PORT",
                   help="show the loop live in the web viewer on this port (paced to real time); "
                        "the guidance is an orange arrow from the base")
    p.add_argument("--host", default="127.0.0.1", help="viewer address to bind (default 127.0.0.1)")
    p.set_defaults(func=run)


def _direction_words(v) -> str:
    names = (("+x", "-x"), ("+y", "-y"), ("+z", "-z"))
    k = max(range(3), key=lambda i: abs(v[i]))
    return names[k][0 if v[k] > 0 else 1]


def _plot(result, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    r = result.records
    t = r["time_s"] - r["time_s"][0]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    if r["approach"].any():  # the move from the start pose, reported apart from tracking
        ax[0].axvspan(0.0, t[r["approach"]].max(), color="0.9", label="approach from the start")
    ax[0].plot(t, 1e3 * r["position_error_m"], lw=0.8, label="tool position error")
    ax[0].plot(t, 1e3 * r["ik_position_error_m"], lw=0.8, label="IK (degradation) error")
    ax[0].set_ylabel("mm")
    ax[0].legend(loc="upper right")
    ax[1].step(t, r["level"], where="post")
    ax[1].set_ylabel("IK level")
    ax[1].set_yticks([0, 2, 3, 4, 5])
    ax[2].plot(t, 1e3 * np.linalg.norm(r["guidance_m"], axis=1), lw=0.8)
    ax[2].set_ylabel("guidance (mm)")
    ax[2].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class _Guidance:
    """Prints the guidance when the level changes or the advice moves by more than a few mm/deg."""

    def __init__(self):
        self.level = 5
        self.shown = None  # the guidance vector last printed (m, world)

    def _changed(self, g) -> bool:
        import numpy as np

        from tentacle.core.frames import angle_between

        if self.shown is None:
            return True
        a, b = float(np.linalg.norm(g)), float(np.linalg.norm(self.shown))
        if abs(a - b) > GUIDANCE_CHANGE_M or (a > 0) != (b > 0):
            return True
        return a > 0 and math.degrees(angle_between(g, self.shown)) > GUIDANCE_CHANGE_DEG

    def __call__(self, rec) -> None:
        import numpy as np

        t, level, g = float(rec["time_s"]), int(rec["level"]), np.array(rec["guidance_m"], dtype=float)
        if level == 5:
            if self.level != 5:
                print(f"t = {t:6.2f} s  back at level 5")
            self.level, self.shown = 5, None
            return
        if level == self.level and not self._changed(g):
            return
        self.level, self.shown = level, g
        dist = float(np.linalg.norm(g))
        if dist > 0:
            u = g / dist
            print(f"t = {t:6.2f} s  level {level}: move the base {100 * dist:.1f} cm "
                  f"toward {_direction_words(u)} ({u[0]:+.2f}, {u[1]:+.2f}, {u[2]:+.2f}) world")
        else:
            print(f"t = {t:6.2f} s  level {level}: searching where to move")


def _target(scene, name: str):
    if name not in {t.name for t in scene.targets}:
        raise CommandInputError(f"--target: scene {scene.name!r} has no target {name!r}; it has "
                                f"{[t.name for t in scene.targets]}")
    return scene.target(name)


def _motion(args, scene):
    """The base motion and the duration to track it for."""
    import numpy as np

    from tentacle.driver import load_base_motion, synthetic_hand_motion

    if args.motion == "synthetic":
        duration = _bounded(SYNTHETIC_DURATION_S if args.duration is None else args.duration, args.rate)
        return synthetic_hand_motion(scene.T_world_base, duration, np.random.default_rng(args.seed)), duration
    motion = load_base_motion(args.motion, scene.T_world_base)
    return motion, _bounded(motion.duration_s if args.duration is None else args.duration, args.rate)


def _bounded(duration: float, rate: float) -> float:
    """The duration, if it holds at least one control period and its cycles fit in memory
    (checked before the hand motion is made)."""
    if duration * rate < 1.0:
        raise CommandInputError(f"--rate {rate:g} Hz is one cycle every {1.0 / rate:g} s, longer than "
                                f"the {duration:g} s to track: raise --rate or --duration")
    if duration * rate > MAX_CYCLES:
        raise CommandInputError(f"--duration {duration:g} s at --rate {rate:g} Hz is "
                                f"{duration * rate:.0f} cycles; at most {MAX_CYCLES} are kept")
    return duration


def _live_view(args, motion, show):
    """The web viewer and a cycle callback that feeds it (paced to real time without a bus)."""
    import time

    from tentacle import content as content_mod
    from tentacle.commands.view import check_port, refuse_taken_port
    from tentacle.viewer import TrackView

    refuse_taken_port(args.host, args.view, option="--view")
    live = TrackView(content_mod.load(args.scene, target=args.target), motion, host=args.host, port=args.view)
    check_port(live.viewer.server.get_port(), args.host, args.view, live.close, option="--view")
    print(f"live view at {live.url}", flush=True)
    wall0 = [None]

    def on_cycle(rec) -> None:
        show(rec)
        live.update(rec)
        if args.port is None:  # simulated time: pace it so the view is watchable
            t = float(rec["time_s"]) - motion.start_s
            if wall0[0] is None:
                wall0[0] = time.perf_counter()
            lag = wall0[0] + t - time.perf_counter()
            if lag > 0:
                time.sleep(lag)

    return live, on_cycle


def _track(args, scene, target, motion, kwargs):
    """Run the loop in simulated time, or on the servos (a real or simulated bus).

    Returns None when a fault stopped it (said in one line); a port or calibration file that
    cannot be used is bad input and raised before the loop starts.
    """
    from tentacle.driver import Calibration, default_calibration_path, power_up_calibration, track

    if args.port is None:
        return _unless_stopped(track, scene, target, motion, **kwargs)
    from tentacle.commands.servo import open_bus

    calibration = None
    if args.calibration or args.port != "sim":
        calibration = Calibration.load(args.calibration or default_calibration_path(), port=args.port)
    with open_bus(args) as (bus, sim):
        bus.connect()
        if calibration is None:
            calibration = power_up_calibration(sim.config)
            print("simulated arm at its zero pose, calibrated")
        return _unless_stopped(track, scene, target, motion, bus=bus, calibration=calibration, **kwargs)


def _unless_stopped(track, *args, **kwargs):
    from tentacle.driver import DriverError

    try:
        return track(*args, **kwargs)
    except DriverError as exc:
        print(f"tentacle track: stopped: {exc}")
        return None


def _summary(result) -> None:
    s = result.summary
    mode = "real time on the servos" if result.realtime else "simulated time"
    print(f"tracked {s.duration_s:.2f} s at {result.rate_hz:g} Hz ({s.n_cycles} cycles, {mode}"
          + (f", {s.n_late_cycles} late" if result.realtime else "") + ")")
    print("time at level:  " + "  ".join(f"{L}: {s.time_at_level_s[L]:.2f} s" for L in (5, 4, 3, 2, 0)
                                          if s.time_at_level_s[L] > 0 or L == 5))
    _errors(s)
    print(f"branch switches: {s.branch_switches} ({s.unforced_branch_switches} while the branch was "
          f"still available); held cycles: {s.n_held}; colliding candidates rejected: {s.n_collision_rejected}")
    c, u = s.cycle_compute_s, s.cycle_cpu_s
    print(f"cycle compute (ms): p50 {1e3 * c['p50']:.2f}  p90 {1e3 * c['p90']:.2f}  p99 {1e3 * c['p99']:.2f}  "
          f"max {1e3 * c['max']:.2f}  (CPU p99 {1e3 * u['p99']:.2f})")


def _mm(e: dict) -> str:
    return "  ".join(f"{k} {1e3 * e[k]:.2f}" for k in ("p50", "p90", "p99", "max"))


def _errors(s) -> None:
    """The approach from the start pose apart, then the tracking error after it."""
    if s.n_approach_cycles:
        a = s.approach_position_error_m
        print(f"approach from the start pose: {s.approach_s:.2f} s ({s.n_approach_cycles} cycles), "
              f"tool position error max {1e3 * a['max']:.2f} mm (not counted below)")
    if s.n_approach_cycles == s.n_cycles:
        print("tracking: none (the run ended during the approach; raise --duration)")
        return
    after = "after the approach" if s.n_approach_cycles else "all cycles"
    print(f"tool position error (mm), {after}: {_mm(s.position_error_m)}")
    if not math.isnan(s.position_error_level5_m["p50"]):
        print(f"tool position error (mm), level 5: {_mm(s.position_error_level5_m)}")
    de = s.direction_error_rad
    print("tool direction error (deg): " + "  ".join(f"{k} {math.degrees(de[k]):.2f}"
                                                    for k in ("p50", "p90", "p99", "max")))


def _write_outputs(result, args) -> None:
    """The CSV and the plot, both or neither (atomic writes, committed together)."""
    import contextlib

    from tentacle.core.files import atomic_path

    with contextlib.ExitStack() as stack:
        if args.png:
            _plot(result, stack.enter_context(atomic_path(args.png)))
        if args.out:
            result.save_csv(stack.enter_context(atomic_path(args.out)))
    for f in (args.out, args.png):
        if f:
            print(f"wrote {f}")


def run(args) -> int:
    from tentacle import env
    from tentacle.driver import TrackSettings

    scene = env.Scene.load(args.scene)
    target = _target(scene, args.target)
    motion, duration = _motion(args, scene)
    show = _Guidance()
    live, on_cycle = _live_view(args, motion, show) if args.view is not None else (None, show)
    kwargs = dict(duration_s=duration, rate_hz=args.rate, on_cycle=on_cycle,
                  settings=TrackSettings(check_collisions=not args.no_collisions))
    try:
        result = _track(args, scene, target, motion, kwargs)
    finally:
        if live is not None:
            live.close()
    if result is None:
        return 2
    _summary(result)
    _write_outputs(result, args)
    return 0 if result.status == "completed" else 130
