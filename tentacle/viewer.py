"""The interactive 3-D viewer (viser): a scene, the IK branches of a target, a plan's motion.

Shows the IK construction of paper section III (the line L, the base and tip planes, each
range along L as in figure 16) with one translucent ghost arm per solution and a slider per
range that slides l3 along L; a plan plays along its timed trajectory. viser serves its own
web client from the installed package, so nothing is fetched from the network.
"""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np

from tentacle.branches import branch_color, branch_label
from tentacle.content import Content
from tentacle.ikview import LEVEL_TEXT
from tentacle.planview import drawable, tip_trace

log = logging.getLogger(__name__)

GHOST_OPACITY = 0.4
PLAY_RATE_HZ = 30.0
_OBJECT_RGB = (150, 160, 180)
_START_RGB = (40, 40, 40)
_ARM_RGB = (230, 140, 40)
_GOAL_RGB = (140, 90, 50)
_TARGET_RGB = (220, 40, 40)
_OTHER_TARGET_RGB = (240, 130, 170)
_TRACE_RGB = (150, 60, 190)
_POINTING_RGB = (110, 110, 110)


def _rgb(c) -> tuple[int, int, int]:
    return tuple(int(round(255 * v)) for v in c)


def _wxyz(R: np.ndarray) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3.from_matrix(R).wxyz


class _ArmNodes:
    """Seven link meshes under one scene-tree prefix, posed together from q."""

    def __init__(self, scene, content: Content, prefix: str, rgb, opacity=None,
                 visible=True):
        self._content = content
        self.prefix = prefix
        self.handles = [
            scene.add_mesh_simple(f"{prefix}/l{k}", v, f, color=rgb, opacity=opacity,
                                  visible=visible, cast_shadow=False, receive_shadow=False)
            for k, (v, f) in enumerate(content.link_geometry())
        ]

    def set_q(self, q) -> None:
        T = self._content.link_poses(q)
        for h, Tk in zip(self.handles, T):
            h.position = Tk[:3, 3]
            h.wxyz = _wxyz(Tk[:3, :3])

    def set_visible(self, visible: bool) -> None:
        for h in self.handles:
            h.visible = visible


class Viewer:
    """A running viser server showing ``content``.

    Parameters
    ----------
    content : tentacle.content.Content
    host : str, default "127.0.0.1" (only this machine)
    port : int, default 8080 (0 is not allowed by viser; pick a free one)

    Attributes
    ----------
    server : viser.ViserServer
    url : str, the address to open
    range_sliders : list of the per-range slider handles (in ``content.ik.ranges`` order)
    time_slider, play_button : plan playback controls (None without a solved plan)
    """

    def __init__(self, content: Content, host: str = "127.0.0.1", port: int = 8080):
        import viser

        self.content = content
        self.server = viser.ViserServer(host=host, port=int(port), verbose=False,
                                        label=f"tentacle: {content.name}")
        self.url = f"http://{host}:{self.server.get_port()}"
        self.range_sliders = []
        self.ghosts: list[_ArmNodes] = []
        self.time_slider = None
        self.play_button = None
        self._playing = threading.Event()
        self._stop = threading.Event()
        self._player = None
        s = self.server
        s.scene.set_up_direction("+z")
        s.gui.configure_theme(control_width="large")
        s.gui.add_markdown(f"**tentacle** - `{content.source.name}`")
        self._add_scene()
        if content.ik is not None:
            self._add_ik()
        if content.plan is not None:
            self._add_plan()
        self._set_camera()
        log.info("viewer of %s at %s", content.name, self.url)

    # -- scene ---------------------------------------------------------------------------
    def _add_scene(self) -> None:
        from tentacle.env.render import object_mesh

        c, sc = self.content, self.server.scene
        if c.scene is not None:
            for o in c.scene.objects:
                m = object_mesh(o)
                sc.add_mesh_simple(f"/scene/objects/{o.name}", np.asarray(m.vertices),
                                   np.asarray(m.faces), color=_OBJECT_RGB, opacity=0.85,
                                   flat_shading=True)
        T = c.T_world_base
        sc.add_frame("/scene/base", wxyz=_wxyz(T[:3, :3]), position=T[:3, 3],
                     axes_length=0.03, axes_radius=0.0015)
        sc.add_box("/scene/base/mount", dimensions=(0.03, 0.03, 0.01), color=(90, 90, 90),
                   position=(-c.arm.lengths[0], 0.0, -0.008))
        numbers = c.numbers  # a tour: the visiting order
        for name, p, d in c.targets:
            shown = name == c.target_name
            L = 0.04 if shown else 0.03
            sc.add_arrows(f"/scene/targets/{name}", np.array([[p - L * d, p]]),
                          _TARGET_RGB if shown else _OTHER_TARGET_RGB, shaft_radius=0.0015,
                          head_radius=0.004, head_length=0.01)
            label = f"{numbers[name]}. {name}" if name in numbers else name
            sc.add_label(f"/scene/targets/{name}/label", label, position=p - L * d)
        self.start_arm = _ArmNodes(sc, c, "/scene/start_arm", _START_RGB, opacity=0.7)
        self.start_arm.set_q(c.start)
        self._add_samples()

    def _add_samples(self) -> None:
        """An inspection tour's surface samples, one point cloud per state (seen, coverable
        but missed, unreachable), coloured as in ``tentacle render``."""
        from matplotlib.colors import to_rgb

        from tentacle.pictures import SAMPLE_COLORS

        cov = self.content.coverage
        if cov is None or cov.points is None:
            return
        for state, (color, label) in SAMPLE_COLORS.items():
            P = np.asarray(cov.points)[np.asarray(cov.state) == state]
            if len(P):
                self.server.scene.add_point_cloud(
                    f"/coverage/{label.replace(' ', '').replace(',', '-')}", P,
                    colors=_rgb(to_rgb(color)), point_size=0.002)

    # -- IK of the shown target -----------------------------------------------------------
    def _add_ik(self) -> None:
        c, iv, sc, gui = self.content, self.content.ik, self.server.scene, self.server.gui
        sc.add_line_segments("/ik/L", iv.line_world[None], (20, 20, 20), thickness=0.0015)
        sc.add_label("/ik/L/label", "L", position=iv.line_world[1])
        quad = np.array([[0, 1, 2], [0, 2, 3]])
        sc.add_mesh_simple("/ik/base_plane", iv.base_plane_world, quad, color=(230, 60, 60),
                           opacity=0.12, side="double", cast_shadow=False)
        sc.add_mesh_simple("/ik/tip_plane", iv.tip_plane_world, quad, color=(60, 180, 60),
                           opacity=0.12, side="double", cast_shadow=False)
        sc.add_icosphere("/ik/foot", radius=0.003, color=(20, 20, 20), position=iv.foot_world)
        range_nodes = []
        for seg in iv.ranges:
            rgb = _rgb(seg.color)
            range_nodes.append(sc.add_line_segments(f"/ik/ranges/r{seg.index}",
                                                    seg.drawn_world[None], rgb,
                                                    thickness=0.004))
            sc.add_arrows(f"/ik/ranges/r{seg.index}/direction", seg.arrow_world[None], rgb,
                          shaft_radius=0.001, head_radius=0.003, head_length=0.006)
        res = iv.result
        folder = gui.add_folder(f"IK of {c.target_name}")
        with folder:
            gui.add_markdown(
                f"level **{LEVEL_TEXT.get(iv.level, iv.level)}**; {len(iv.ghosts)} solutions "
                f"on {len(iv.ranges)} ranges along L (s: joint 4 from the target's foot, "
                f"along l3, mm); position error {1e3 * res.position_error:.1f} mm, "
                f"direction error {np.degrees(res.direction_error):.1f} deg")
            show = gui.add_checkbox("show ghosts and ranges", True)
            for i, (q, br) in enumerate(zip(iv.ghosts, iv.ghost_branches)):
                rgb = _POINTING_RGB if br is None else _rgb(branch_color(br))
                g = _ArmNodes(sc, c, f"/ik/ghosts/g{i}", rgb, opacity=GHOST_OPACITY)
                g.set_q(q)
                self.ghosts.append(g)
            for seg in iv.ranges:
                lo, hi = 1e3 * seg.s_min, 1e3 * seg.s_max
                point = hi - lo < 1e-3
                sl = gui.add_slider(
                    f"r{seg.index} {branch_label(seg.branch)}", min=round(lo, 3),
                    max=round(hi + (1e-3 if point else 0.0), 3),
                    step=max(round((hi - lo) / 100, 3), 1e-3),
                    initial_value=round(0.5 * (lo + hi), 3), disabled=point,
                    hint=f"slides l3 along L: joint 4 at s = {lo:+.1f}..{hi:+.1f} mm")
                sl.on_update(self._range_callback(seg.index))
                self.range_sliders.append(sl)

        @show.on_update
        def _(_event) -> None:
            for g in self.ghosts:
                g.set_visible(show.value)
            for h in range_nodes:
                h.visible = show.value

    def _range_callback(self, i: int):
        def cb(event) -> None:
            self.set_range(i, 1e-3 * float(event.target.value))
        return cb

    def set_range(self, i: int, s: float) -> np.ndarray:
        """Move ghost ``i`` to joint 4 at ``s`` metres along L; returns its q (6,)."""
        q = self.content.ik.ghost_at(i, s)
        self.ghosts[i].set_q(q)
        return q

    # -- plan ------------------------------------------------------------------------------
    def _add_plan(self) -> None:
        c, plan, sc, gui = self.content, self.content.plan, self.server.scene, self.server.gui
        folder = gui.add_folder("Plan")
        with folder:
            gui.add_markdown(f"{c.plan_title()}; collision model `{c.model}`")
            if not drawable(plan):
                return
            traj = c.trajectory
            trace = tip_trace(traj, c.arm, c.T_world_base)
            sc.add_line_segments("/plan/tip_trace", np.stack([trace[:-1], trace[1:]], axis=1),
                                 _TRACE_RGB, thickness=0.0015)
            self.goal_arm = _ArmNodes(sc, c, "/plan/goal_arm", _GOAL_RGB, opacity=0.35)
            self.goal_arm.set_q(plan.path[-1])
            self.plan_arm = _ArmNodes(sc, c, "/plan/arm", _ARM_RGB)
            self.plan_arm.set_q(plan.path[0])
            self.play_button = gui.add_button("play / pause")
            self.loop = gui.add_checkbox("loop", True)
            self.speed = gui.add_slider("speed", min=0.1, max=2.0, step=0.1, initial_value=1.0)
            self.time_slider = gui.add_slider("time (s)", min=0.0,
                                              max=round(traj.duration_s, 3), step=0.01,
                                              initial_value=0.0)

        @self.time_slider.on_update
        def _(_event) -> None:
            self.set_time(self.time_slider.value)

        @self.play_button.on_click
        def _(_event) -> None:
            if self._playing.is_set():
                self._playing.clear()
            else:
                if self.time_slider.value >= traj.duration_s - 1e-6:
                    self.time_slider.value = 0.0
                self._playing.set()

        self._player = threading.Thread(target=self._play_loop, name="tentacle-player",
                                        daemon=True)
        self._player.start()

    def set_time(self, t: float) -> np.ndarray:
        """Pose the plan's arm at time ``t`` seconds of the trajectory; returns q (6,)."""
        q, _, _ = self.content.trajectory.sample(float(t))
        self.plan_arm.set_q(q)
        return q

    def play(self) -> None:
        """Start playing the plan (as the play button does)."""
        self._playing.set()

    def _play_loop(self) -> None:
        dt = 1.0 / PLAY_RATE_HZ
        duration = self.content.trajectory.duration_s
        while not self._stop.is_set():
            if not self._playing.wait(timeout=0.2):
                continue
            t = self.time_slider.value + dt * self.speed.value
            if t >= duration:
                if self.loop.value:
                    t = 0.0
                else:
                    t = duration
                    self._playing.clear()
            self.time_slider.value = round(t, 3)  # its callback poses the arm
            time.sleep(dt)

    # -- camera and lifetime -----------------------------------------------------------------
    def _set_camera(self) -> None:
        c = self.content
        pts = [c.world_points(c.start)]
        for _, p, _ in c.targets:
            pts.append(p[None])
        if c.ik is not None:
            pts.append(c.world_points(c.ik.ghosts).reshape(-1, 3))
        pts = np.vstack(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, r = 0.5 * (lo + hi), max(0.5 * float(np.max(hi - lo)), 0.1)
        cam = self.server.initial_camera
        cam.look_at = centre
        cam.position = centre + r * np.array([1.6, -2.2, 1.4])
        cam.up = (0.0, 0.0, 1.0)

    def node_names(self) -> list[str]:
        """Names of every node in the server's scene tree (what clients are sent)."""
        return sorted(self.server.scene._handle_from_node_name)  # noqa: SLF001

    def close(self) -> None:
        """Stop playback and the server."""
        self._stop.set()
        self._playing.clear()
        if self._player is not None:
            self._player.join(timeout=2.0)
        self.server.stop()


class TrackView:
    """Live view of the handheld tracking loop (``tentacle track --view``).

    The scene and the target as in :class:`Viewer`, plus the arm where the loop commands
    it on the moving base, the base frame, and, whenever the IK level is below 5, the
    guidance arrow from the base: the way and distance the user should move it. Feed it
    each cycle's record with :meth:`update`; it draws at most ``max_rate_hz``.
    """

    def __init__(self, content: Content, motion, host: str = "127.0.0.1", port: int = 8080,
                 max_rate_hz: float = 30.0):
        self.viewer = Viewer(content, host=host, port=port)
        self.url = self.viewer.url
        self._motion = motion
        self._period = 1.0 / max_rate_hz
        self._last = -math.inf
        sc = self.viewer.server.scene
        self.viewer.start_arm.set_visible(False)
        self._arm = _ArmNodes(sc, content, "/track/arm", _GOAL_RGB)
        self._base = sc.add_frame("/track/base", axes_length=0.03, axes_radius=0.0015)
        self._guide = None
        self._status = self.viewer.server.gui.add_markdown("tracking: waiting for the loop")

    def update(self, record) -> None:
        """Show one cycle (a ``driver.tracking.RECORD_DTYPE`` record)."""
        t = float(record["time_s"])
        if t - self._last < self._period:
            return
        self._last = t
        c = self.viewer.content
        T = self._motion.pose(t)
        from tentacle.env import link_transforms

        poses = T @ link_transforms(c.arm, np.asarray(record["q"], float))
        for h, Tk in zip(self._arm.handles, poses):
            h.position = Tk[:3, 3]
            h.wxyz = _wxyz(Tk[:3, :3])
        self._base.position = T[:3, 3]
        self._base.wxyz = _wxyz(T[:3, :3])
        level = int(record["level"])
        g = np.asarray(record["guidance_m"], float)
        dist = float(np.linalg.norm(g))
        sc = self.viewer.server.scene
        if self._guide is not None:
            self._guide.remove()
            self._guide = None
        if level < 5 and dist > 0:
            self._guide = sc.add_arrows("/track/guidance", np.array([[T[:3, 3], T[:3, 3] + g]]),
                                        (230, 120, 0), shaft_radius=0.002, head_radius=0.006,
                                        head_length=0.012)
            self._status.content = (f"t = {t:.2f} s, **level {level}**: move the base "
                                    f"{100 * dist:.1f} cm along the orange arrow")
        else:
            err = 1e3 * float(record["position_error_m"])
            self._status.content = f"t = {t:.2f} s, level {level}, tool error {err:.1f} mm"

    def node_names(self) -> list[str]:
        return self.viewer.node_names()

    def close(self) -> None:
        self.viewer.close()
