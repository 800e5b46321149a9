"""Regenerate the figures in docs/img/ (matplotlib only, no display needed).

    .venv/bin/python docs/make_figures.py

* ``grasp_frame.png``  — the grasp frame (x approach, y closing, z thickness), the rigid
  fingers at ±width/2 reaching ``depth`` past the centre, and the pre-grasp 15 cm back
  along −x. Dimensions follow collector/grasping/grippers.py (rigid model).
* ``architecture.png`` — processes, packages and storage (same content as the ASCII
  diagram in docs/architecture.md).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

IMG = Path(__file__).resolve().parent / "img"

# rigid gripper model (collector/grasping/grippers.py)
WIDTH, DEPTH = 0.06, 0.02
FINGER_W, FINGER_L, HEIGHT, PALM = 0.01, 0.06, 0.02, 0.01
PREGRASP = 0.15


def _box(ax, lo, hi, color, alpha=0.35):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    faces = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    ax.add_collection3d(Poly3DCollection([v[f] for f in faces], facecolor=color,
                                         edgecolor="k", linewidths=0.4, alpha=alpha))


def grasp_frame(path: Path) -> None:
    fig = plt.figure(figsize=(9, 6.5), dpi=130)
    ax = fig.add_axes((0.0, 0.12, 1.0, 0.82), projection="3d")
    half = WIDTH / 2
    for sign in (1, -1):  # fingers occupy x in (depth - 0.06, depth), |y| in (w/2, w/2 + 0.01)
        y_in, y_out = sign * half, sign * (half + FINGER_W)
        _box(ax, (DEPTH - FINGER_L, min(y_in, y_out), -HEIGHT / 2),
             (DEPTH, max(y_in, y_out), HEIGHT / 2), "#5a8cdc")
    _box(ax, (DEPTH - FINGER_L - PALM, -half - FINGER_W, -HEIGHT / 2),
         (DEPTH - FINGER_L, half + FINGER_W, HEIGHT / 2), "#5a8cdc")
    L = 0.045
    for vec, color, label, off in (((L, 0, 0), "#d62728", "x approach", (0.004, 0, -0.008)),
                                   ((0, L, 0), "#2ca02c", "y closing", (0, 0.004, 0.004)),
                                   ((0, 0, L), "#1f77b4", "z thickness", (0, 0, 0.004))):
        ax.quiver(0, 0, 0, *vec, color=color, linewidth=2.5, arrow_length_ratio=0.15)
        ax.text(*(np.array(vec) + off), label, color=color, fontsize=10, weight="bold")
    ax.scatter([0], [0], [0], color="k", s=25)
    # depth: from the centre to the finger tips along +x, drawn beside the +y finger
    yd = half + FINGER_W + 0.006
    ax.plot([0, DEPTH], [yd, yd], [HEIGHT / 2, HEIGHT / 2], color="k", lw=1.5)
    ax.plot([0, 0], [yd, yd], [HEIGHT / 2 - 0.004, HEIGHT / 2 + 0.004], color="k", lw=1)
    ax.plot([DEPTH] * 2, [yd, yd], [HEIGHT / 2 - 0.004, HEIGHT / 2 + 0.004], color="k", lw=1)
    ax.text(DEPTH / 2, yd + 0.004, HEIGHT / 2 + 0.004, "depth", fontsize=9)
    # width: between the inner finger faces at the tips
    ax.plot([DEPTH + 0.004] * 2, [-half, half], [-HEIGHT / 2] * 2, color="k", lw=1.5)
    ax.text(DEPTH + 0.006, -half, -HEIGHT / 2 - 0.01, "width (fingers at y = ±width/2)",
            fontsize=9)
    ax.plot([-PREGRASP, 0], [0, 0], [0, 0], color="gray", ls="--", lw=1.2)
    ax.scatter([-PREGRASP], [0], [0], color="gray", s=30, marker="s")
    ax.text(-PREGRASP, 0.0, 0.008, "pre-grasp: 15 cm back along -x", fontsize=9,
            color="dimgray")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_xlim(-0.16, 0.06)
    ax.set_ylim(-0.06, 0.06)
    ax.set_zlim(-0.04, 0.05)
    ax.set_box_aspect((0.22, 0.12, 0.09))
    ax.view_init(elev=24, azim=-62)
    ax.set_title("Grasp frame (GraspNet / AnyGrasp convention), rigid gripper model",
                 fontsize=11)
    fig.text(0.03, 0.02,
             "A grasp pose is 7 numbers [qw, qx, qy, qz, tx, ty, tz]: this frame in the OpenCV "
             "camera frame of its capture (metres).\nColumns of R: x = approach (palm to "
             "finger tips), y = closing, z = finger thickness; t = centre between the "
             "fingers.\nThe finger tips reach `depth` past t along +x. Canonical sign "
             "qw >= 0. Dimensions as collector/grasping/grippers.py (width 60 mm shown).",
             fontsize=8.5, va="bottom")
    fig.savefig(path)
    plt.close(fig)


def architecture(path: Path) -> None:
    fig, ax = plt.subplots(figsize=(10, 6.4), dpi=120)
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 64)
    ax.axis("off")

    def box(x, y, w, h, title, body, color):
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.6", fc=color,
                                    ec="k", lw=0.8))
        ax.text(x + w / 2, y + h - 2.2, title, ha="center", va="top", fontsize=9.5,
                weight="bold")
        ax.text(x + w / 2, y + h - 6.0, body, ha="center", va="top", fontsize=7.6)

    def arrow(a, b, text="", both=False):
        ax.add_patch(FancyArrowPatch(a, b, arrowstyle="<|-|>" if both else "-|>",
                                     mutation_scale=10, lw=0.9, color="k"))
        if text:
            ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + 0.8, text, fontsize=7,
                    ha="center", color="#333")

    box(2, 48, 22, 13, "Browser: dashboard", "static/ (HTML+JS)\ndataset, training,\nmodels, evaluation", "#eef5ff")
    box(2, 30, 22, 13, "Browser: operator page", "viser client (WebGL)\npoint cloud, gizmo,\nproposals, preview", "#eef5ff")
    box(32, 30, 34, 31, "softgrasp serve (one process)",
        "FastAPI + uvicorn  :8000\n  REST /api/v1, SSE, dashboard\n\n"
        "viser ViserServer  :8080\n  app/operator OperatorStation\n\n"
        "app/services (captures, proposals,\n  pairs, trials) · app/registry\n"
        "  (CFM preview, ms per grasp)\n\nsupervises ↓ child process", "#fff7e6")
    box(32, 2, 34, 20, "softgrasp worker",
        "app/worker: claims TrainingJobs\n(retrain AE + CFM, auto-collect),\n"
        "heartbeat, writes ModelVersion;\nsame database + blob store as serve\n(may run on another GPU machine)", "#fff7e6")
    box(74, 34, 24, 27, "storage",
        "database (SQLModel tables)\n SQLite WAL  <data>/softgrasp.db\n or PostgreSQL\n"
        "   (SOFTGRASP_DATABASE_URL)\n\nblob store <data>/blobs/\n sha256-addressed files:\n"
        " depth/colour PNG, checkpoints", "#eefbea")
    box(74, 4, 24, 24, "collector/ + model/",
        "camera: synthetic | replay |\n  realsense (pyrealsense2)\nproposer: builtin | anygrasp\n"
        "robot: sim (MuJoCo) | record |\n  franka\nmodel: AE + CFM (torch)", "#f3eefb")
    arrow((24, 54), (32, 54), "HTTP")
    arrow((24, 36), (32, 36), "websocket")
    arrow((66, 47), (74, 47), "SQL + files", both=True)
    arrow((66, 12), (74, 12), "trains")
    arrow((49, 30), (49, 22), "spawn / stop")
    arrow((66, 32), (74, 26), "calls")
    ax.set_title("softgrasp: processes, packages and storage", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    IMG.mkdir(exist_ok=True)
    grasp_frame(IMG / "grasp_frame.png")
    architecture(IMG / "architecture.png")
    print("wrote", IMG / "grasp_frame.png", IMG / "architecture.png")
