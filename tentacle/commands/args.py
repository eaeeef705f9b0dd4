"""Argument checks shared by the sub-commands: argparse ``type=`` callables that refuse a bad
value before any work starts, naming the value and the allowed range.

argparse turns an ``ArgumentTypeError`` into ``tentacle CMD: error: argument --rate: ...``
(exit 1, see ``tentacle.cli``). Checks that need a loaded file (a target name in a scene)
raise :class:`CommandInputError` from the command instead.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from tentacle.core.errors import TentacleError
from tentacle.core.tolerances import DEFAULT_CLEARANCE_M, MAX_CLEARANCE_M

# Sane upper bounds of the CLI's sizes: far above any real use, low enough that a typo
# (1e7 for 10) is refused instead of allocating gigabytes or running for days.
MAX_RATE_HZ = 1000.0  # servo control and tracking loops (the MX-64 bus tops out well below)
MAX_DURATION_S = 3600.0  # one tracking run or one planning budget
MAX_SEED = 2**63 - 1
PORT_RANGE = (1, 65535)
MIN_IMAGE_PX, MAX_IMAGE_PX = 100, 8192
ALLOWED_BAUDS = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)


class CommandInputError(TentacleError, ValueError):
    """A command-line value that the command cannot use (the message names the option)."""


def _fmt(v: float) -> str:
    return f"{v:g}"


def number(lo: float, hi: float, *, integer: bool = False, lo_open: bool = False, unit: str = ""):
    """A ``type=`` that accepts a finite number in ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``)."""
    kind = "an integer" if integer else "a number"
    span = f"{'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}]" + (f" {unit}" if unit else "")

    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind} in {span}, got {text!r}") from None
        ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {kind} in {span}, got {text}")
        return v

    parse.__name__ = "integer" if integer else "number"
    return parse


def finite(text: str) -> float:
    """A ``type=`` for any finite float (coordinates: the library checks their ranges)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return v


seed = number(0, MAX_SEED, integer=True)
tcp_port = number(*PORT_RANGE, integer=True)
rate_hz = number(0.0, MAX_RATE_HZ, lo_open=True, unit="Hz")
duration_s = number(0.0, MAX_DURATION_S, lo_open=True, unit="s")
MAX_APPROACH_M = 0.2  # the approach strategy's longest move (planner.settings.MAX_APPROACH_M)
approach_m = number(0.0, MAX_APPROACH_M, lo_open=True, unit="m")


def approach_settings(args) -> dict:
    """``PlanSettings`` fields of ``--approach`` (refused with any strategy but approach)."""
    if getattr(args, "approach", None) is None:
        return {}
    if args.strategy != "approach":
        raise CommandInputError(f"--approach is for --strategy approach, not {args.strategy!r}")
    from tentacle.planner import PlanSettings

    return {"approach_m": args.approach,
            "approach_min_m": min(args.approach, PlanSettings.approach_min_m)}


clearance_m = number(0.0, MAX_CLEARANCE_M, unit="m")


def add_clearance(p, what: str) -> None:
    """The ``--clearance`` option (metres) of the commands that check paths."""
    p.add_argument("--clearance", type=clearance_m, default=DEFAULT_CLEARANCE_M, metavar="METRES",
                   help=f"{what} keep this distance from the scene, twice it between links "
                        f"(default {DEFAULT_CLEARANCE_M:g} m, at most {MAX_CLEARANCE_M:g})")


def add_links(p) -> None:
    """The ``--links DIR`` option of the commands that check paths: the user's carved links."""
    p.add_argument("--links", metavar="DIR",
                   help="carved links l0.stl..l6.stl and their cover.json in DIR (tentacle "
                   "carve --out); implies --model carved (default: carved now with the "
                   "defaults)")


def collision_model(args) -> tuple[str, str | None]:
    """(model, link_meshes) of ``--model`` (default None: capsules) and ``--links``: a links
    folder is carved links, and asking for capsules with it is bad input."""
    links = getattr(args, "links", None)
    if links is None:
        return args.model or "capsules", None
    if args.model == "capsules":
        raise CommandInputError(f"--links {links}: these are carved links, but --model capsules")
    return "carved", links


def baud(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = None
    if v not in ALLOWED_BAUDS:
        raise argparse.ArgumentTypeError(f"must be one of {list(ALLOWED_BAUDS)}, got {text!r}")
    return v


def output_file(*suffixes: str):
    """A ``type=`` for a file to write: its folder must exist and its suffix be one of ``suffixes``."""

    def parse(text: str) -> str:
        p = Path(text)
        if p.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(
                f"must end in {' or '.join(suffixes)} (the format is chosen by it), got {text!r}")
        folder = p.parent if str(p.parent) else Path(".")
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"folder {str(folder)!r} of {text!r} does not exist")
        if p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a folder, not a file")
        return text

    parse.__name__ = "output file"
    return parse


def output_folder(text: str) -> str:
    """A ``type=`` for a folder to write into: it exists, or its parent does (it is created)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    parent = p.resolve().parent
    if not p.exists() and not parent.is_dir():
        raise argparse.ArgumentTypeError(f"folder {str(parent)!r} (parent of {text!r}) does not exist")
    return text


def joint_vector(text: str):
    """A ``type=`` for six comma-separated joint angles in radians."""
    import numpy as np

    try:
        q = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be 6 comma-separated angles in radians, got {text!r}") from None
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise argparse.ArgumentTypeError(f"must be 6 finite comma-separated angles in radians, got {text!r}")
    return q


def check_within_limits(option: str, q, limits_rad) -> None:
    """Raise :class:`CommandInputError` naming every joint of ``q`` (6,) rad outside
    ``|q_i| <= limits_rad[i]``, in one line."""
    import numpy as np

    q, lim = np.asarray(q, dtype=float), np.asarray(limits_rad, dtype=float)
    bad = np.flatnonzero(np.abs(q) > lim)
    if len(bad):
        joints = ", ".join(f"joint {j + 1} at {q[j]:g} rad (limit +-{lim[j]:.3f})" for j in bad)
        raise CommandInputError(f"{option}: {len(bad)} of 6 joints outside their limits: {joints}")


def servo_ids(text: str) -> tuple[int, ...]:
    """A ``type=`` for the six servo ids of joints 1-6: distinct integers in 0..252."""
    try:
        ids = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be 6 comma-separated integers, got {text!r}") from None
    if len(ids) != 6 or len(set(ids)) != 6 or not all(0 <= i <= 252 for i in ids):
        raise argparse.ArgumentTypeError(f"must be 6 distinct servo ids in 0..252, got {text!r}")
    return ids


def robot_name(text: str) -> str:
    """A ``type=`` for a name that is safe in XML attributes and file names."""
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]{0,63}", text):
        raise argparse.ArgumentTypeError(
            f"must be 1-64 letters, digits, _ or - starting with a letter, got {text!r}")
    return text


def image_size(text: str) -> tuple[int, int]:
    """A ``type=`` for WIDTHxHEIGHT in pixels, each in [MIN_IMAGE_PX, MAX_IMAGE_PX]."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT in pixels, got {text!r}") from None
    if not (MIN_IMAGE_PX <= w <= MAX_IMAGE_PX and MIN_IMAGE_PX <= h <= MAX_IMAGE_PX):
        raise argparse.ArgumentTypeError(
            f"width and height must be in [{MIN_IMAGE_PX}, {MAX_IMAGE_PX}] pixels, got {text!r}")
    return w, h
