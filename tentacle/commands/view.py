"""``tentacle view plan.json | SCENE.yaml``: the interactive 3-D viewer in a local web page."""

from __future__ import annotations

import socket
import sys

from tentacle.core.errors import TentacleError
from tentacle.commands.args import CommandInputError, tcp_port

#: The viewer's port when --port is not given; if it is taken, the next free one is used (said).
DEFAULT_PORT = 8080


def add_content_arguments(p) -> None:
    """The file, --target and the carved-link flags, shared with ``tentacle render``."""
    p.add_argument("file", help="a plan (plan.json), a tour (tour.json) or a scene (SCENE.yaml)")
    p.add_argument("--target", metavar="NAME",
                   help="scene target whose IK branches are shown (default: the plan's "
                   "target, else the scene's first)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--carved", action="store_true",
                   help="draw the carved link meshes (carved now with the defaults)")
    g.add_argument("--links", metavar="DIR",
                   help="draw carved links from l0.stl..l6.stl in DIR (tentacle carve --out)")
    g.add_argument("--capsules", action="store_true",
                   help="draw capsule links even when the plan used carved ones")


def load_content(args):
    """What to show; a file that cannot be shown is one line of bad input (CommandInputError)."""
    from tentacle.content import load

    carved = True if args.carved else (False if args.capsules else None)
    try:
        return load(args.file, target=args.target, links=args.links, carved=carved)
    except TentacleError:
        raise
    except ValueError as exc:  # tentacle.content names the file and the key in plain ValueErrors
        raise CommandInputError(str(exc)) from exc


def register(sub) -> None:
    p = sub.add_parser("view", help="interactive 3-D viewer of a scene, its IK or a plan",
                       description="Start a local web viewer (viser) of a scene or a plan: "
                       "obstacles, targets, every IK solution as a ghost arm with L, the "
                       "base and tip planes and a slider per range, and a plan's animated "
                       "motion. Works offline; stop with Ctrl-C.")
    add_content_arguments(p)
    p.add_argument("--port", type=tcp_port, default=None,
                   help=f"TCP port, 1..65535, refused if taken (default {DEFAULT_PORT}, or the next "
                   "free one)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--plan", metavar="PLAN.json", default=None,
                   help="with a run log (RUN.csv of `tentacle execute --hand`): the plan or tour it "
                   "executed, whose scene is drawn; the run is replayed on the logged base poses")
    p.set_defaults(func=run)


def _replay(args) -> int:
    """``tentacle view RUN.csv --plan PLAN.json``: replay a handheld run until Ctrl-C."""
    from tentacle.driver.handheld import RunLog
    from tentacle.runview import base_motion_of, replay
    from tentacle.viewer import TrackView

    if args.plan is None:
        raise CommandInputError(f"{args.file}: a run log is replayed in its plan's scene: "
                                "give the plan or tour it executed with --plan PLAN.json")
    log = RunLog.read(args.file)
    args.file, plan_file = args.plan, args.plan
    content = load_content(args)
    refuse_taken_port(args.host, args.port)
    view = TrackView(content, base_motion_of(log), host=args.host,
                     port=DEFAULT_PORT if args.port is None else args.port)
    check_port(view.viewer.server.get_port(), args.host, args.port, view.close)
    print(f"replaying {len(log)} cycles ({log.time_s[-1] - log.time_s[0]:.2f} s) of {plan_file}")
    print(f"open {view.url}  (Ctrl-C to stop)", flush=True)
    try:
        replay(view, log)
    finally:
        view.close()
    return 0


def port_taken(host: str, port: int) -> bool:
    """Whether a server could not bind ``host:port`` now (probed as servers bind: SO_REUSEADDR).
    A host that does not resolve counts as free: the server then says what is wrong."""
    try:
        family, kind, proto, _, addr = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except (OSError, UnicodeError):
        return False
    with socket.socket(family, kind, proto) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError:
            return True
    return False


def refuse_taken_port(host: str, asked: int | None, option: str = "--port") -> None:
    """An explicit port that is taken is bad input (viser would move on to the next one)."""
    if asked is not None and port_taken(host, asked):
        raise CommandInputError(f"{option}: port {asked} on {host} is taken; choose another port")


def check_port(served: int, host: str, asked: int | None, close, option: str = "--port") -> None:
    """After the server started: an explicit port it did not get (taken since the probe) is
    refused, the server closed with ``close()``; the default port moving on is said on stderr."""
    wanted = DEFAULT_PORT if asked is None else asked
    if served == wanted:
        return
    if asked is not None:
        close()
        raise CommandInputError(f"{option}: port {asked} on {host} is taken; choose another port")
    print(f"port {wanted} on {host} is taken: serving on {served} instead", file=sys.stderr, flush=True)


def run(args) -> int:
    import time

    if str(args.file).lower().endswith(".csv"):
        return _replay(args)
    if args.plan is not None:
        raise CommandInputError("--plan: only with a run log (RUN.csv)")
    content = load_content(args)
    from tentacle.viewer import Viewer

    port = DEFAULT_PORT if args.port is None else args.port
    refuse_taken_port(args.host, args.port)
    try:
        viewer = Viewer(content, host=args.host, port=port)
    except OSError as exc:
        raise OSError(f"cannot serve on {args.host}:{port}: {exc.strerror or exc}") from exc
    check_port(viewer.server.get_port(), args.host, args.port, viewer.close)
    what = f"target {content.target_name}" if content.target_name else "no target"
    if content.ik is not None:
        what += f" (IK level {content.ik.level}, {len(content.ik.ghosts)} solutions)"
    if content.plan is not None:
        what += f", {content.plan_title()}"
    print(f"viewing {content.name}: {what}")
    print(f"open {viewer.url}  (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    finally:
        viewer.close()
