"""Pictures of robots at work, in the style of the paper's figures.

Modules are drawn by their outer faces only (so a 32^3 robot stays fast and readable):
faces whose pump is on in blue with thrust arrows, faces that see the goal in yellow,
the others grey; face 1 (the preferred face) is outlined in green; the goal is orange,
with the line from the robot's centre to the goal.  2D robots are drawn as squares.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mhpsim.model import rotation as rot
from mhpsim.errors import MhpsimError
from mhpsim.model.robot import FACE_AXIS, Robot
from mhpsim.engine.recording import goal_at, goal_path

#: Most frames of one animation (``--fps`` x ``--seconds``).
MAX_FRAMES = 3600

BLUE, YELLOW, GREY, ORANGE, GREEN = "#1f5fbf", "#f2c418", "#c8c8c8", "#f07f12", "#1a9a3a"
MAX_ARROWS = 150


def _face_corners(robot: Robot, idx) -> np.ndarray:
    """(F, 4, 3) corners of the given external faces, body frame."""
    r = robot.ext_centre[idx]
    a = FACE_AXIS[robot.ext_face[idx]]
    t1 = np.eye(3)[(a + 1) % 3] * 0.5 * robot.module_size
    t2 = np.eye(3)[(a + 2) % 3] * 0.5 * robot.module_size
    return np.stack([r - t1 - t2, r + t1 - t2, r + t1 + t2, r - t1 + t2], axis=1)


def snapshot(robot: Robot, pos, quat, goal, pumps=None, d=None, title: str = "", out=None, ax=None,
             frame_goal: bool = False, goal_path=None, legend: bool = True):
    """Draw one pose.  ``pumps``/``d``: (F_act,) bools for the actuated external faces;
    ``goal_path`` (K, 3): a moving goal's path, drawn as a thin orange line.

    The view is centred on the robot (half-width 1.6 x its bounding radius), with the
    goal drawn when inside it and otherwise its direction and distance; with
    ``frame_goal`` the view is centred between robot and goal and holds both.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    act = np.nonzero(robot.ext_active)[0]
    F = len(act)
    pumps = np.zeros(F, bool) if pumps is None else np.asarray(pumps, bool)
    d = np.zeros(F, bool) if d is None else np.asarray(d, bool)
    R = rot.matrix(np.asarray(quat, float)[None])[0]
    pos, goal = np.asarray(pos, float), np.asarray(goal, float)
    colours = np.where(pumps, BLUE, np.where(d, YELLOW, GREY))
    corners = _face_corners(robot, act) @ R.T + pos                    # (F, 4, 3) world
    centres = robot.ext_centre[act] @ R.T + pos
    thrust = -(robot.ext_normal[act] @ R.T)
    pref = robot.ext_face[act] == 0
    L = 1.6 * robot.bounding_radius
    view = pos
    if frame_goal:
        view = 0.5 * (pos + goal)
        L = max(L, 0.5 * float(np.linalg.norm(goal - pos)) + robot.bounding_radius + 1.0)
    if goal_path is not None:       # only the part inside the view (mplot3d does not clip lines)
        goal_path = np.array(goal_path, float)
        goal_path[~np.all(np.abs(goal_path - view) <= L, axis=1)] = np.nan
    own = ax is None
    if robot.dim == 3:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        if own:
            fig = plt.figure(figsize=(6, 6))
            ax = fig.add_subplot(projection="3d")
        # back-face culling: only faces turned towards the camera (mplot3d sorts polygons
        # by depth only approximately, so hidden faces would show through)
        el, az = np.radians(ax.elev), np.radians(ax.azim)
        eye = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        seen = (robot.ext_normal[act] @ R.T) @ eye > 1e-9
        # uniform edge style: mplot3d reorders face colours when it depth-sorts but not
        # per-polygon edge widths, so the preferred face is outlined by separate lines
        ax.computed_zorder = False          # draw in zorder: the goal (zorder 5) is never hidden by the robot
        poly = Poly3DCollection(corners[seen], facecolors=colours[seen], edgecolor="#7a7a7a",
                                linewidth=0.15, alpha=1.0, zorder=1)
        ax.add_collection3d(poly)
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        sq = corners[seen & pref]
        if len(sq):
            edges = np.concatenate([sq[:, [i, (i + 1) % 4]] for i in range(4)])
            ax.add_collection3d(Line3DCollection(edges, colors=GREEN, linewidths=0.8, zorder=2))
        on = np.nonzero(pumps & seen)[0][:: max(1, int((pumps & seen).sum()) // MAX_ARROWS + 1)]
        if len(on):
            ax.quiver(*centres[on].T, *(thrust[on] * robot.module_size * 1.2).T, color=BLUE, linewidth=0.8)
        _goal_marks_3d(ax, pos, goal, L if not frame_goal else 1e300)
        if goal_path is not None:
            ax.plot(*goal_path.T, color=ORANGE, lw=0.8, alpha=0.6)
        for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(view[k] - L, view[k] + L)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_zlabel("z (cm)")
    else:
        from matplotlib.collections import LineCollection, PolyCollection
        if own:
            fig, ax = plt.subplots(figsize=(6, 6))
        s = robot.module_size
        sq = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]) * 0.5 * s
        mods = (robot.centres[:, None, :] + sq[None]) @ R.T + pos
        ax.add_collection(PolyCollection(mods[:, :, :2], facecolors="#eeeeee", edgecolors="#999999", linewidths=0.3))
        seg = _edge_segments(corners)
        ax.add_collection(LineCollection(seg, colors=colours, linewidths=3.0))
        ax.add_collection(LineCollection(seg[pref], colors=GREEN, linewidths=1.0))
        on = np.nonzero(pumps)[0]
        if len(on):
            ax.quiver(centres[on, 0], centres[on, 1], thrust[on, 0], thrust[on, 1], color=BLUE, angles="xy",
                      scale_units="xy", scale=1 / (1.2 * s), width=0.004)
        gv = goal[:2] - pos[:2]
        dist = np.linalg.norm(gv)
        far = dist > L and not frame_goal
        end = pos[:2] + (gv / dist * L * 0.95 if far else gv)
        ax.plot([pos[0], end[0]], [pos[1], end[1]], color=ORANGE, lw=1, ls="--")
        if goal_path is not None:
            ax.plot(goal_path[:, 0], goal_path[:, 1], color=ORANGE, lw=0.8, alpha=0.6)
        if not far:
            ax.add_patch(plt.Circle(goal[:2], 0.5, color=ORANGE, zorder=5))
        else:                               # outside the view: a marker at its edge, in the goal's direction
            ax.plot(*end, marker=(3, 0, np.degrees(np.arctan2(gv[1], gv[0])) - 90), color=ORANGE, ms=10, zorder=5)
            ax.annotate(f"goal {dist:.1f} cm", end, xytext=(-8, 8), textcoords="offset points", color=ORANGE,
                        fontsize=8, ha="right")
        ax.set_xlim(view[0] - L, view[0] + L)
        ax.set_ylim(view[1] - L, view[1] + L)
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
    ax.set_title(title, fontsize=9)
    if legend:
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
        handles = [Patch(color=BLUE, label="pump on"), Patch(color=YELLOW, label="sees the goal"),
                   Patch(color=GREY, label="other outer face"), Line2D([], [], color=GREEN, label="face 1 (preferred)"),
                   Line2D([], [], color=ORANGE, marker="o", ls="--", label="goal (a marker at the edge when outside)")]
        ax.legend(handles=handles, loc="upper left", fontsize=6.5, framealpha=0.85)
    if own and out is not None:
        from mhpsim.fileio import atomic_output
        from mhpsim.viz.files import save_figure
        fig = ax.figure
        fig.tight_layout()
        try:
            with atomic_output(out) as tmp:
                save_figure(fig, tmp, 110, Path(out).suffix.lstrip(".").lower() or "png")
        except ValueError as e:
            raise MhpsimError(f"cannot write {str(out)!r}: {e}") from None
        finally:
            plt.close(fig)
    return ax


#: the 3D view of :func:`shape_picture` (Matplotlib's default elevation and azimuth, degrees)
SHAPE_VIEW = (30.0, -60.0)


def shape_picture(robot: Robot, ax, title: str = "", raster: bool = False) -> None:
    """A shape alone (thumbnails, ``mhpsim shapes render``): every outer face that faces the
    viewer (``SHAPE_VIEW``; the others are hidden behind them on a closed surface and are not
    drawn) shaded by its direction, the view fitted to the shape, no goal.  ``raster``: the
    axes go into vector files as an image (thumbnails of large shapes)."""
    act = np.arange(len(robot.ext_face))
    corners = _face_corners(robot, act)
    shade = np.array(["#9fb6d6", "#6f8fbf", "#c9d6e8", "#8ea6cc", "#e3eaf4", "#5a7bb0"])
    colours = shade[robot.ext_face]
    lo, hi = corners.reshape(-1, 3).min(axis=0), corners.reshape(-1, 3).max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    if raster:
        ax.set_rasterized(True)
    if robot.dim == 3:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        elev, azim = np.radians(SHAPE_VIEW)
        eye = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
        front = robot.ext_normal @ eye > 0
        ax.view_init(elev=SHAPE_VIEW[0], azim=SHAPE_VIEW[1])
        ax.add_collection3d(Poly3DCollection(corners[front], facecolors=colours[front], edgecolor="#4a4a4a",
                                             linewidth=0.2))
        for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(mid[k] - half, mid[k] + half)
        ax.set_box_aspect((1, 1, 1))
    else:
        from matplotlib.collections import PolyCollection
        s = robot.module_size
        sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.5 * s
        ax.add_collection(PolyCollection(robot.centres[:, None, :2] + sq[None], facecolors="#9fb6d6",
                                         edgecolors="#4a4a4a", linewidths=0.3))
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def _edge_segments(corners):
    """2D: the outer edge of each face square seen from above (the segment at z > 0 side)."""
    # for faces 1-4 the square spans z in [-s/2, s/2]; its top edge is corners 2->3 or 1->2
    top = corners[:, :, 2] >= corners[:, :, 2].max(axis=1, keepdims=True) - 1e-12
    segs = np.zeros((len(corners), 2, 2))
    for i in range(len(corners)):
        pts = corners[i][top[i]][:, :2]
        segs[i] = pts[:2]
    return segs


def _goal_marks_3d(ax, pos, goal, L):
    gv = goal - pos
    dist = np.linalg.norm(gv)
    far = dist > L
    end = pos + (gv / dist * L * 0.95 if far else gv)
    ax.plot(*np.stack([pos, end]).T, color=ORANGE, lw=1, ls="--", zorder=4)
    ax.scatter(*(goal if not far else end), color=ORANGE, s=80 if not far else 60, marker="o" if not far else "^",
               edgecolors="#7a3a00", linewidths=0.6, zorder=5, depthshade=False)
    if far:
        ax.text(*end, f"  goal {dist:.1f} cm", color=ORANGE, fontsize=8, zorder=5)


def render_recording(rec: dict, robot: Robot, trial: int, time: float | None, out) -> Path:
    """Snapshot of a recorded trial at the recorded step nearest ``time`` (default: the last)."""
    valid = rec["valid"]
    if not 0 <= trial < len(valid):
        raise MhpsimError(f"trial {trial} is not in the recording (it has {len(valid)})")
    steps = np.nonzero(valid[trial])[0]
    j = steps[-1] if time is None else steps[np.argmin(np.abs(rec["t"][steps] - time))]
    meta = rec["meta"]
    title = (f"{meta['controller']}  t = {rec['t'][j]:.1f} s  lines "
             f"{''.join('1' if b else '0' for b in rec['lines'][trial, j]) or '-'}")
    path = goal_path(rec, trial)
    snapshot(robot, rec["pos"][trial, j], rec["quat"][trial, j], goal_at(rec, trial, j), rec["pumps"][trial, j],
             rec["d"][trial, j], title=title, out=out, frame_goal=path is not None,
             goal_path=None if path is None else path[: int(np.searchsorted(steps, j)) + 1])
    return Path(out)


def animate(rec: dict, robot: Robot, trial: int, out, fps: int = 12, seconds: float = 15.0) -> Path:
    """A GIF of a recorded trial: ``fps * seconds`` frames spread over the whole trial,
    each titled with the clock, the controller and the power-line states; the camera
    keeps robot and goal in view (centred between them)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    valid = rec["valid"]
    if not 0 <= trial < len(valid):
        raise MhpsimError(f"trial {trial} is not in the recording (it has {len(valid)})")
    if not str(out).lower().endswith(".gif"):
        raise MhpsimError(f"animations are written as GIF; got {str(out)!r}")
    if not 1 <= fps <= 60 or not 0 < seconds or fps * seconds > MAX_FRAMES:
        raise MhpsimError(f"an animation has at most {MAX_FRAMES} frames at 1..60 fps; got {fps} fps x {seconds:g} s")
    steps = np.nonzero(valid[trial])[0]
    n = max(2, min(len(steps), int(fps * seconds)))
    frames = steps[np.linspace(0, len(steps) - 1, n).round().astype(int)]
    meta = rec["meta"]
    path = goal_path(rec, trial)
    fig = plt.figure(figsize=(5.5, 5.5))
    ax = fig.add_subplot(projection="3d") if robot.dim == 3 else fig.add_subplot()

    def draw(j):
        ax.clear()
        lines = "".join("1" if b else "0" for b in rec["lines"][trial, j]) or "-"
        snapshot(robot, rec["pos"][trial, j], rec["quat"][trial, j], goal_at(rec, trial, j), rec["pumps"][trial, j],
                 rec["d"][trial, j], title=f"{meta['controller']}   t = {rec['t'][j]:7.1f} s   lines {lines}", ax=ax,
                 frame_goal=True, goal_path=path)
        return []

    import sys
    from mhpsim.fileio import atomic_output
    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    bar = None
    if sys.stderr.isatty():                   # progress on a terminal only
        from tqdm import tqdm
        bar = tqdm(total=len(frames), unit="frame", desc="animate", file=sys.stderr, leave=False)
    try:
        with atomic_output(out) as tmp:
            anim.save(tmp, writer=PillowWriter(fps=fps),
                      progress_callback=(lambda i, n: bar.update(1)) if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
        plt.close(fig)
    return Path(out)
