"""Replaying a handheld run (``run.csv`` of ``tentacle execute --hand``) in the web viewer:
the arm as it was commanded, on the base where the hand had it (issue 26)."""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial.transform import Rotation

from tentacle.driver import BaseMotion
from tentacle.driver.tracking import RECORD_DTYPE


def base_motion_of(log) -> BaseMotion:
    """The logged base poses as a :class:`driver.BaseMotion` (queried by the viewer)."""
    quats = Rotation.from_euler("xyz", log.base_rpy_rad).as_quat()  # URDF rpy: extrinsic x-y-z
    return BaseMotion(log.time_s, log.base_position_m, quats, source="run log")


def records_of(log) -> np.ndarray:
    """The log's rows as the tracking view's records (commanded q, level, tool error)."""
    rec = np.zeros(len(log), dtype=RECORD_DTYPE)
    rec["time_s"] = log.time_s
    rec["level"] = np.clip(log.level, 0, 5)  # -1 (uncompensated): drawn as "no IK"
    rec["q"] = log.q
    rec["position_error_m"] = log.tool_error_m
    rec["direction_error_rad"] = log.direction_error_rad
    rec["base_position_m"] = log.base_position_m
    rec["base_rpy_rad"] = log.base_rpy_rad
    return rec


def replay(view, log, speed: float = 1.0, loops: int | None = None, sleep=time.sleep) -> None:
    """Feed ``view`` (a ``viewer.TrackView``) the log's cycles at ``speed`` times real time,
    ``loops`` times (None: until interrupted)."""
    records = records_of(log)
    t = log.time_s - log.time_s[0]
    n = 0
    while loops is None or n < loops:
        view._last = -np.inf  # noqa: SLF001  (start the view's rate limiter over)
        wall0 = time.perf_counter()
        for k, rec in enumerate(records):
            lag = wall0 + t[k] / speed - time.perf_counter()
            if lag > 0:
                sleep(lag)
            view.update(rec)
        n += 1
