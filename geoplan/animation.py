"""arm.gif: the arm moving along the planned motion with its end-effector trace, for report.md.

Matplotlib draws the frames (the report's figure size, 1100 x 650, and colours) and Pillow, which
matplotlib already needs, writes the GIF: code hosts show it inline. The frames are view.py's:
along the retimed trajectory in real time, or along s without timing; at most FRAMES of them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FRAMES = 48
COLOURS = 32  # of the GIF's one palette


def write_animation(folder: Path) -> Path | None:
    """Write ``folder``/arm.gif (None when the robot or the path cannot be read)."""
    from .report import _robot

    summary = json.loads((folder / "summary.json").read_text())
    return write_animation_for(folder, summary, _robot(summary, folder))


def write_animation_for(folder: Path, summary: dict, robot) -> Path | None:
    """:func:`write_animation` with ``folder``'s summary and robot (None: not found) read already."""
    from PIL import Image

    from .kinematics import kinematics
    from .report import COLORS, LABELS, _figure, equal_axes, sphere_surface
    from .view import motion, pedestal

    frames = motion(folder, summary)
    if robot is None or frames is None:
        return None
    pick = np.unique(np.linspace(0, len(frames["q"]) - 1, FRAMES).round().astype(int))
    kin = kinematics(robot)
    chains = [pedestal(kin.chain_points(frames["q"][k])) for k in pick]
    tips = kin.position_many(frames["q"][pick])
    path = frames["path"]
    xyz = np.column_stack([path["x"], path["y"], path["z"]])
    fig = _figure()
    ax = fig.add_subplot(projection="3d")
    p0, p1 = np.array(summary["start_position_m"]), np.array(summary["goal_position_m"])
    ax.plot(*np.stack([p0, p1]).T, color=COLORS["straight_line"], ls=":", lw=2, label=LABELS["straight_line"])
    ax.plot(*xyz.T, color=COLORS["collocation"], lw=1, alpha=0.35)
    for sphere in summary.get("obstacles", {}).get("spheres", []):
        ax.plot_surface(*sphere_surface(sphere["center_m"], sphere["radius_m"]), color="#d62728",
                        alpha=0.4, linewidth=0)
    # the moving artists are drawn over a saved background (blitting): 5 ms a frame, not 100
    (arm,) = ax.plot([], [], [], color="0.25", lw=5, marker="o", ms=6, label="arm", animated=True)
    (trace,) = ax.plot([], [], [], color=COLORS["collocation"], lw=3, animated=True,
                       label=f"{LABELS['collocation']}: end effector")
    ax.scatter(0, 0, 0, color="black", marker="s", s=50)
    equal_axes(ax, np.vstack([xyz, *chains]))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    title = ax.set_title(" ", animated=True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images, palette = [], None
    order = [len(pick) - 1] + list(range(len(pick)))  # the last frame first: it has every colour
    for j, (k, chain) in ((j, (pick[j], chains[j])) for j in order):
        arm.set_data_3d(*chain.T)
        trace.set_data_3d(*tips[: j + 1].T)
        when = "" if frames["t"] is None else f"t = {frames['t'][k]:.2f} s, "
        title.set_text(f"{summary['name']}: {when}s = {frames['s'][k]:.2f}")
        fig.canvas.restore_region(background)
        for artist in (arm, trace, title):
            ax.draw_artist(artist)
        rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
        # one palette for all frames, no dithering: unchanged pixels stay equal, and Pillow
        # writes only the changed region of each frame
        if palette is None:
            palette = rgb.quantize(COLOURS, dither=Image.Dither.NONE)
            continue
        images.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    step = 1e3 * frames["t"][pick[1]] - 1e3 * frames["t"][pick[0]] if frames["t"] is not None else 60.0
    tmp = folder / ".arm.gif.tmp"
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=max(int(round(step)), 20), optimize=False)
    tmp.replace(folder / "arm.gif")
    return folder / "arm.gif"
