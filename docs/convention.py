"""Draw the kinematic convention (docs/img/convention.png): run ``python docs/convention.py``."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tentacle import ik  # noqa: E402

arm = ik.Arm()
q = np.radians([35.0, -60.0, 50.0, 40.0, -50.0, 45.0])
pts = arm.joint_points(q)
p, d = arm.fk(q)
res = ik.solve(arm, p, d)
psi = q[0] + q[1] + q[2]
u = np.array([np.cos(psi), np.sin(psi), 0.0])
foot = np.array([p[0], p[1], 0.0])

fig = plt.figure(figsize=(8, 6.5))
ax = fig.add_subplot(projection="3d")
# base plane z = 0 and the tip plane (vertical, through L)
g = np.linspace(-0.12, 0.22, 2)
X, Y = np.meshgrid(g, g)
ax.plot_surface(X, Y, 0 * X, color="tab:red", alpha=0.08)
s = np.linspace(-0.2, 0.12, 2)
z = np.linspace(-0.05, 0.15, 2)
S, Z = np.meshgrid(s, z)
ax.plot_surface(foot[0] + S * u[0], foot[1] + S * u[1], Z, color="tab:green", alpha=0.10)
line = foot[None, :] + np.outer(np.linspace(-0.2, 0.12, 2), u)
ax.plot(*line.T, "k--", lw=1)
ax.text(*(foot + 0.12 * u), "L", fontsize=12)
colors = ["0.4", "tab:red", "tab:red", "tab:orange", "tab:green", "tab:green", "tab:blue"]
for k in range(7):
    ax.plot(*pts[k:k + 2].T, "-", color=colors[k], lw=4, solid_capstyle="round")
    mid = 0.5 * (pts[k] + pts[k + 1])
    ax.text(*(mid + [0, 0, 0.012]), f"l{k}", fontsize=9)
ax.scatter(*pts[1:7].T, color="k", s=18)
for k in range(1, 7):
    ax.text(*(pts[k] + [0.006, -0.012, -0.012]), f"J{k}", fontsize=8)
ax.quiver(*p, *(0.05 * d), color="k", lw=2)
ax.text(*(p + 0.055 * d), "tool direction d", fontsize=9)
ax.quiver(0, 0, 0, 0.06, 0, 0, color="0.2", lw=1)
ax.quiver(0, 0, 0, 0, 0.06, 0, color="0.2", lw=1)
ax.quiver(0, 0, 0, 0, 0, 0.06, color="0.2", lw=1)
ax.text(0.065, 0, 0, "x", fontsize=9)
ax.text(0, 0.065, 0, "y", fontsize=9)
ax.text(0, 0, 0.065, "z", fontsize=9)
for r in res.ranges:
    if r.branch == (1, -1 if q[1] < 0 else 1, -1 if q[4] < 0 else 1):
        seg = foot[None, :] + np.outer([r.s_min, r.s_max], u)
        ax.plot(*seg.T, color="tab:purple", lw=6, alpha=0.6)
ax.set_title("Base plane z = 0 (red, joints 1-3 about +z), tip plane (green, joints 4-6)\n"
             "l3 lies on L = base plane ∩ tip plane; purple: where J4 can slide (this branch)",
             fontsize=9)
ax.set_box_aspect((1, 1, 0.6))
ax.set_xlim(-0.08, 0.2)
ax.set_ylim(-0.08, 0.2)
ax.set_zlim(-0.05, 0.12)
ax.view_init(elev=22, azim=-120)
ax.set_xticklabels([])
ax.set_yticklabels([])
ax.set_zticklabels([])
fig.tight_layout()
fig.savefig("docs/img/convention.png", dpi=110)
print("wrote docs/img/convention.png")
