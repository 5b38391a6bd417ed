"""Render a picture of a rerun recording for the README, from the recording itself.

The viewer cannot run without a display here, so this draws with matplotlib
what the ``.rrd`` file holds, read back with rerun's own reader: the entities,
colours and timelines the viewer would show.

    python docs/render_recording.py maze [--out docs/recording_maze.png]
    python docs/render_recording.py arm  [--out docs/recording_arm.png]

``maze`` plans case 1 of the study with the APF planner, records it and draws
the 2D view at two points of the ``iteration`` timeline (mid-search and the
end). ``arm`` plans MotionBenchMaker ``bookshelf_small`` problem 2 (dev) for the Panda and draws the 3D view
(obstacles, the task-space trees, the end-effector traces, the robot's link
frames) next to the joint-angle plot.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _rgb(packed: int) -> tuple[float, float, float]:
    return ((packed >> 24) & 255) / 255, ((packed >> 16) & 255) / 255, ((packed >> 8) & 255) / 255


def _draw_maze(ax, data: dict, root: str, upto: int | None, title: str) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Rectangle

    b = data[f"{root}/world/bounds"]
    (cx, cy), (hx, hy) = b.column("Boxes2D:centers")[0][0], b.column("Boxes2D:half_sizes")[0][0]
    ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, fill=False, lw=1.5, ec="0.35"))
    e = data[f"{root}/world/circles"]
    for (x, y), (r, _) in zip(e.column("Ellipses2D:centers")[0], e.column("Ellipses2D:half_sizes")[0], strict=True):
        ax.add_patch(Circle((x, y), r, fc="0.8", ec="0.35", lw=1.2))
    e = data[f"{root}/world/rectangles"]
    for (x, y), (w, h) in zip(e.column("Boxes2D:centers")[0], e.column("Boxes2D:half_sizes")[0], strict=True):
        ax.add_patch(Rectangle((x - w, y - h), 2 * w, 2 * h, fc="0.8", ec="0.35", lw=1.2))
    for name in ("tree/start", "tree/goal"):
        ent = data[f"{root}/{name}"]
        its = np.array(ent.column("iteration"))
        keep = its <= (upto if upto is not None else its.max())
        segs = np.array([s[0] for s in ent.column("LineStrips2D:strips")])[keep]
        color = _rgb(ent.column("LineStrips2D:colors")[0][0])
        ax.add_collection(LineCollection(segs, colors=[color], linewidths=0.7, alpha=0.85))
        pts = np.array([p[0] for p in ent.column("Points2D:positions")])[keep]
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color=color)
    if upto is None:
        for stage, lw in (("raw", 1.0), ("shortened", 1.4), ("smoothed", 2.6)):
            ent = data.get(f"{root}/path/{stage}")
            if ent is None:
                continue
            p = np.array(ent.column("LineStrips2D:strips")[0][0])
            ax.plot(p[:, 0], p[:, 1], "-", lw=lw, color=_rgb(ent.column("LineStrips2D:colors")[0][0]), label=stage)
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    for name, c in (("start", "tab:red"), ("goal", "tab:blue")):
        (x, y), = data[f"{root}/{name}"].column("Points2D:positions")[0]
        ax.plot(x, y, "o", ms=8, color=c, mec="k")
        ax.annotate(name, (x, y), xytext=(5, 5), textcoords="offset points", fontsize=9)
    ax.set_xlim(cx - hx - 1, cx + hx + 1)
    ax.set_ylim(cy - hy - 1, cy + hy + 1)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def maze(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from manip_planner.bench.maze_study import CASES, planners_for
    from manip_planner.query.solve import solve
    from manip_planner.spaces.maze2d import load_maze
    from manip_planner.viz import RecordingTarget, read_recording, record_maze

    m = load_maze()
    case = CASES[0]
    result = solve(m, case.start, case.goal, planners_for(case)["rrt-connect"], seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        info = record_maze(result, m, target=RecordingTarget.file(Path(tmp) / "maze.rrd"))
        data = read_recording(info.path)
    its = np.array(data["maze/tree/start"].column("iteration") + data["maze/tree/goal"].column("iteration"))
    mid = int(np.median(its))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    _draw_maze(axes[0], data, "maze", mid, f"iteration {mid} (mid-search): start tree (red), goal tree (blue)")
    _draw_maze(axes[1], data, "maze", None,
               f"iteration {its.max()}: raw, shortened and smoothed (green) paths")
    fig.suptitle("Rerun recording of an RRT-Connect query in the 2D maze (drawn from the .rrd file)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def arm(out: Path) -> None:
    """Plan for the Panda with the arm API, record, and draw the recording's 3D content and joint plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from manip_planner.api import plan_mbm
    from manip_planner.bench.problems import default_mbm_dir
    from manip_planner.viz import RecordingTarget, read_recording, record_arm

    plan = plan_mbm(default_mbm_dir() / "bookshelf_small.json", 2, seed=0, time_limit=5.0)
    with tempfile.TemporaryDirectory() as tmp:
        info = record_arm(plan, target=RecordingTarget.file(Path(tmp) / "arm.rrd"))
        data = read_recording(info.path)
    fig = plt.figure(figsize=(13, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    boxes = data.get("arm/world/boxes")
    if boxes is not None:
        for c, h, q in zip(boxes.column("Boxes3D:centers")[0], boxes.column("Boxes3D:half_sizes")[0],
                           boxes.column("Boxes3D:quaternions")[0], strict=True):
            _box_faces(ax, np.array(c), np.array(h), np.array(q), color=(0.6, 0.6, 0.65, 0.18))
    n_steps = data["arm/joints"].rows_with("Scalars:scalars")
    for row, alpha in ((1, 0.25), (n_steps, 0.9)):  # the robot at the start and at the end of the motion
        _draw_robot(ax, data, row, alpha)
    for name in ("tree/start", "tree/goal"):
        ent = data.get(f"arm/{name}")
        if ent is None:
            continue
        color = _rgb(ent.column("LineStrips3D:colors")[0][0])
        for s in ent.column("LineStrips3D:strips"):
            p = np.array(s[0])
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=0.6, color=color, alpha=0.8)
    for stage in ("raw", "shortened", "smoothed"):
        ent = data.get(f"arm/path/{stage}")
        if ent is None:
            continue
        p = np.array(ent.column("LineStrips3D:strips")[0][0])
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=3 if stage == "smoothed" else 1.3,
                color=_rgb(ent.column("LineStrips3D:colors")[0][0]), label=f"{stage} (EE trace)")
    ax.plot([], [], "-", color="tab:red", label="start tree (EE)")
    ax.plot([], [], "-", color="tab:blue", label="goal tree (EE)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_xlim(-0.3, 0.9)
    ax.set_ylim(-0.6, 0.6)
    ax.set_zlim(0.0, 1.2)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-128)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("scene, robot meshes (start faint, end solid), task-space trees, EE traces", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    joints = data["arm/joints"]
    t = np.array([v for v in joints.column("time") if v is not None], dtype=float)
    q = np.array([v for v in joints.column("Scalars:scalars") if v is not None])
    names = next(v for v in joints.column("SeriesLines:names") if v is not None)
    t = t / 1e9 if t.max() > 1e6 else t
    for j in range(q.shape[1]):
        ax2.plot(t, q[:, j], label=names[j])
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("joint angle (rad)")
    ax2.legend(fontsize=7, ncol=2)
    ax2.set_title("executed motion: joint angles", fontsize=10)
    fig.suptitle("Rerun recording of a Panda plan (drawn from the .rrd file)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def _rot(q_xyzw) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q_xyzw).as_matrix()


def _box_triangles(h: np.ndarray) -> np.ndarray:
    """``(12, 3, 3)`` triangles of a box of half sizes ``h`` centred at the origin."""
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * h
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return np.array([[c[a], c[b], c[d]] for a, b, _, d in quads] + [[c[b], c[k], c[d]] for _, b, k, d in quads])


def _box_faces(ax, c, h, q, color) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tri = _box_triangles(h) @ _rot(q).T + c
    ax.add_collection3d(Poly3DCollection(tri, facecolors=[color], edgecolors=[(0.4, 0.4, 0.45, 0.5)], linewidths=0.3))


def _stl_triangles(blob: bytes) -> np.ndarray:
    """``(T, 3, 3)`` triangles of an STL file (binary or ASCII)."""
    if len(blob) >= 84:
        n = int(np.frombuffer(blob[80:84], dtype="<u4")[0])
        if 84 + 50 * n == len(blob):
            rec = np.frombuffer(blob[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
            return rec["v"].astype(float)
    import re

    vals = [float(x) for x in re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", blob) for x in x]
    return np.array(vals).reshape(-1, 3, 3)


def _pose(ent, row: int) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation of a Transform3D entity at a (1-based, clamped) row."""
    tr, q = ent.column("Transform3D:translation"), ent.column("Transform3D:quaternion")
    i = min(row, len(tr)) - 1
    return _rot(q[i][0]), np.array(tr[i][0])


def _draw_robot(ax, data: dict, row: int, alpha: float) -> None:
    """The robot's meshes and primitives from the recording, at motion row ``row``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    links = [k for k in data if k.startswith("arm/robot/") and k.count("/") == 2]
    for link in links:
        R_l, t_l = _pose(data[link], row + 1)  # row 1 of a link is the start configuration at iteration 0
        for geom in [k for k in data if k.startswith(link + "/geom")]:
            g = data[geom]
            R_g, t_g = _pose(g, 1)
            scale = np.array(g.column("Transform3D:scale")[0][0]) if "Transform3D:scale" in g.columns else np.ones(3)
            if "Asset3D:blob" in g.columns:
                tri = _stl_triangles(bytes(g.column("Asset3D:blob")[0][0])) * scale
            elif "Boxes3D:half_sizes" in g.columns:
                tri = _box_triangles(np.array(g.column("Boxes3D:half_sizes")[0][0]))
            else:
                continue
            tri = (tri @ R_g.T + t_g) @ R_l.T + t_l
            nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
            shade = 0.45 + 0.5 * np.abs(nrm @ light)
            colors = np.column_stack([shade * 0.92, shade * 0.92, shade * 0.95, np.full(len(shade), alpha)])
            ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, linewidths=0))


def main() -> None:
    ap = argparse.ArgumentParser(description="Render a README picture of a rerun recording.")
    ap.add_argument("what", choices=["maze", "arm"])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    out = args.out or HERE / f"recording_{args.what}.png"
    (maze if args.what == "maze" else arm)(out)


if __name__ == "__main__":
    main()
