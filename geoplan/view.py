"""view.html: the arm in 3-D, playing its motion, in one self-contained page per results folder.

The page is plotly.js (the bundle the plotly Python package ships, copied once next to the
results' index as plotly.min.js and shared by every page; no network, no server). plotly.js
because it brings WebGL 3-D with orbit, pan and zoom, animation frames, a slider and buttons:
what MeshCat-style viewers offer, with nothing to write in JavaScript but a few lines (its
Python package is used for that file only: the figure is plain JSON written here).

The arm is drawn from the robot's forward kinematics at each frame as the planner sees it: its
links' capsules of ``collision_radius`` (cylinders and joint spheres, a mesh), along the retimed
trajectory in real time (30 frames a second, 40 to 90 frames), or along s without timing. The ghost is the joint-linear motion at the same
fraction of the motion, off until switched on. ``view.html#t=0.5`` opens at half the motion.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from functools import cache
from pathlib import Path

import numpy as np

from .outputs import write_atomic

BUNDLE = "plotly.min.js"
FPS, MIN_FRAMES, MAX_FRAMES = 30, 40, 90
SIDES = 10  # of the arm's cylinders and spheres


def plotly_bundle() -> Path:
    """plotly.js as the plotly Python package ships it (``pip install plotly``)."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("the plotly package is not installed")
    return Path(spec.submodule_search_locations[0]) / "package_data" / BUNDLE


def motion(folder: Path, summary: dict) -> dict | None:
    """The frames of the motion: ``t`` [s] (None without timing), ``s``, ``q`` (frames, n)
    [rad] of the plan and ``ghost`` (frames, n) of the joint-linear motion; None without a path."""
    from .report import _columns, path_tables

    path_t, _, traj_t = path_tables(folder, summary)
    if path_t is None:
        return None
    s_path, q_path = path_t["s"], _columns(path_t, "q")
    if traj_t is not None and summary.get("timing", {}).get("status") == "solved":
        times, q_traj = traj_t["t"], _columns(traj_t, "q")
        count = int(np.clip(round(times[-1] * FPS), MIN_FRAMES, MAX_FRAMES))
        t = np.linspace(0.0, times[-1], count)
        q = np.column_stack([np.interp(t, times, q_traj[:, j]) for j in range(q_traj.shape[1])])
        # s of each frame: the path sample nearest in joint space (for the label only)
        s = s_path[np.argmin(((q[:, None, :] - q_path[None, :, :]) ** 2).sum(axis=2), axis=1)]
    else:
        t, s = None, np.linspace(0.0, 1.0, MIN_FRAMES + 20)
        q = np.column_stack([np.interp(s, s_path, q_path[:, j]) for j in range(q_path.shape[1])])
    start, goal = np.array(summary["start"]), np.array(summary["goal"])
    fraction = np.linspace(0.0, 1.0, len(q))[:, None]
    return {"t": t, "s": s, "q": q, "ghost": start + fraction * (goal - start), "path": path_t}


def write_view(folder: Path) -> Path | None:
    """Write ``folder``/view.html (and plotly.min.js next to ``folder``, once); None when the
    robot or the path cannot be read."""
    from .report import _robot

    summary = json.loads((folder / "summary.json").read_text())
    return write_view_for(folder, summary, _robot(summary, folder))


def write_view_for(folder: Path, summary: dict, robot) -> Path | None:
    """:func:`write_view` with ``folder``'s summary and robot (None: not found) read already."""
    from .kinematics import kinematics
    from .report import shown_shooting

    frames = motion(folder, summary)
    if robot is None or frames is None:
        return None
    kin = kinematics(robot)
    arm = [pedestal(kin.chain_points(q)) for q in frames["q"]]
    ghost = [pedestal(kin.chain_points(q)) for q in frames["ghost"]]
    shot = shown_shooting(folder, len(summary["start"]))
    figure = _figure(summary, frames, arm, ghost, shot, kin.position_many(frames["ghost"]),
                     robot.collision_radius)
    bundle = folder.parent / BUNDLE
    source = plotly_bundle()
    if not bundle.exists() or bundle.stat().st_size != source.stat().st_size:
        shutil.copyfile(source, bundle)
    page = PAGE.format(title=f"{summary['name']}: geoplan view", bundle=f"../{BUNDLE}",
                       figure=json.dumps(figure, separators=(",", ":")))
    write_atomic(folder / "view.html", page)
    return folder / "view.html"


def pedestal(chain: np.ndarray) -> np.ndarray:
    """The chain's points from the base frame's origin on (the first joint may stand on a
    pedestal, as the Panda's does)."""
    return np.vstack([np.zeros(3), chain])


def _points(chain: np.ndarray) -> dict:
    return {"x": chain[:, 0].tolist(), "y": chain[:, 1].tolist(), "z": chain[:, 2].tolist()}


def _label(summary: dict, frames: dict, k: int) -> str:
    time = "–" if frames["t"] is None else f"{frames['t'][k]:.3f} s"
    angles = ", ".join(f"{v:+.3f}" for v in frames["q"][k])
    return f"t = {time}   s = {frames['s'][k]:.3f}   q = [{angles}] rad"


def capsule_vertices(chain: np.ndarray, radius: float) -> np.ndarray:
    """(V, 3) vertices [m] of the arm as the planner sees it: a cylinder of ``radius`` round every
    link, a sphere at every joint (together, the links' capsules), SIDES around; their triangles
    are :func:`capsule_triangles` of the number of points, so frames move the vertices only."""
    angles = np.linspace(0.0, 2 * np.pi, SIDES, endpoint=False)
    vertices = []
    for a, b in zip(chain[:-1], chain[1:]):
        axis = b - a
        length = np.linalg.norm(axis)
        w = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
        u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        ring = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * np.cross(w, u))
        vertices += [a + ring, b + ring]
    vertices += [c + 1.15 * radius * _unit_sphere() for c in chain]
    return np.vstack(vertices)


@cache
def _unit_sphere() -> np.ndarray:
    """(SIDES (SIDES / 2 + 1), 3) points of the unit sphere, latitude by latitude."""
    lat, lon = np.linspace(0, np.pi, SIDES // 2 + 1), np.linspace(0.0, 2 * np.pi, SIDES, endpoint=False)
    return np.array([[np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)] for t in lat for p in lon])


@cache
def capsule_triangles(points: int) -> np.ndarray:
    """(F, 3) vertex indices of :func:`capsule_vertices`' triangles for a chain of ``points``."""
    triangles, base = [], 0
    for _ in range(points - 1):  # a cylinder: two rings
        triangles += _band(base, base + SIDES)
        base += 2 * SIDES
    rings = SIDES // 2 + 1
    for _ in range(points):  # a sphere: latitude rings
        for i in range(rings - 1):
            triangles += _band(base + i * SIDES, base + (i + 1) * SIDES)
        base += rings * SIDES
    return np.array(triangles)


def _band(lower: int, upper: int) -> list[tuple[int, int, int]]:
    """The triangles joining the ring of SIDES vertices from index ``lower`` to the one from ``upper``."""
    return [triangle for k in range(SIDES) for triangle in
            ((lower + k, lower + (k + 1) % SIDES, upper + k),
             (lower + (k + 1) % SIDES, upper + (k + 1) % SIDES, upper + k))]


def _mesh(chain: np.ndarray, radius: float) -> dict:
    vertices = capsule_vertices(chain, radius).round(5)
    return {"x": vertices[:, 0].tolist(), "y": vertices[:, 1].tolist(), "z": vertices[:, 2].tolist()}


def _figure(summary: dict, frames: dict, arm: list, ghost: list, shot, linear_xyz: np.ndarray,
            radius: float) -> dict:
    """The plotly figure (data, layout, frames) as plain JSON-able dicts."""
    from .report import COLORS, LABELS, cube

    path = frames["path"]
    xyz = np.column_stack([path["x"], path["y"], path["z"]])
    p0, p1 = np.array(summary["start_position_m"]), np.array(summary["goal_position_m"])
    arm_style = {"type": "scatter3d", "mode": "lines+markers", "hoverinfo": "skip"}
    triangles = capsule_triangles(len(arm[0]))
    data = [
        {"type": "mesh3d", "name": f"arm (capsules of radius {radius:g} m)", "showlegend": True,
         "color": "#8a8a8a", "flatshading": False, "hoverinfo": "skip",
         "lighting": {"ambient": 0.55, "diffuse": 0.8, "specular": 0.3},
         "i": triangles[:, 0].tolist(), "j": triangles[:, 1].tolist(), "k": triangles[:, 2].tolist(),
         **_mesh(arm[0], radius)},
        dict(arm_style, name="joint-linear ghost", visible="legendonly", opacity=0.5,
             line={"color": COLORS["joint_linear"], "width": 10}, marker={"size": 5, "color": COLORS["joint_linear"]},
             **_points(ghost[0])),
        {"type": "scatter3d", "mode": "lines", "name": LABELS["collocation"],
         "line": {"color": COLORS["collocation"], "width": 6}, **_points(xyz)},
        {"type": "scatter3d", "mode": "lines", "name": LABELS["joint_linear"],
         "line": {"color": COLORS["joint_linear"], "width": 3}, **_points(linear_xyz)},
        {"type": "scatter3d", "mode": "lines", "name": LABELS["straight_line"],
         "line": {"color": COLORS["straight_line"], "width": 3, "dash": "dot"}, **_points(np.stack([p0, p1]))},
    ]
    if shot is not None:
        name, table = shot
        data.append({"type": "scatter3d", "mode": "lines", "name": LABELS[name],
                     "line": {"color": COLORS[name], "width": 3, "dash": "dash"},
                     **_points(np.column_stack([table["x"], table["y"], table["z"]]))})
    everything = np.vstack([xyz, linear_xyz, *arm, *ghost])
    floor = summary.get("obstacles", {}).get("floor_m")
    if floor is not None:  # in view
        everything = np.vstack([everything, [everything[0, 0], everything[0, 1], floor]])
    data += _world(summary, everything)
    centre, half = cube(everything, 1.1)
    axis = lambda i, label: {"range": [centre[i] - half, centre[i] + half], "title": {"text": label}}  # noqa: E731
    count = len(arm)
    real_time = frames["t"] is not None
    step_ms = 1e3 * frames["t"][-1] / (count - 1) if real_time else 50.0
    names = [f"{k}" for k in range(count)]
    animation = {"frame": {"duration": step_ms, "redraw": True}, "transition": {"duration": 0},
                 "fromcurrent": True, "mode": "immediate"}
    layout = {
        "title": {"text": f"{summary['name']}: {summary.get('description') or 'geoplan'}"},
        "scene": {"xaxis": axis(0, "x [m]"), "yaxis": axis(1, "y [m]"), "zaxis": axis(2, "z [m]"),
                  "aspectmode": "cube"},
        "margin": {"l": 0, "r": 0, "t": 50, "b": 0}, "legend": {"x": 0.01, "y": 0.98},
        "annotations": [_annotation(_label(summary, frames, 0))],
        "updatemenus": [
            {"type": "buttons", "direction": "left", "x": 0.02, "y": 0.06, "xanchor": "left",
             "buttons": [{"label": "play", "method": "animate", "args": [None, animation]},
                         {"label": "pause", "method": "animate",
                          "args": [[None], {"mode": "immediate", "frame": {"duration": 0, "redraw": False}}]},
                         {"label": "joint-linear ghost", "method": "restyle",
                          "args": [{"visible": True}, [1]], "args2": [{"visible": "legendonly"}, [1]]}]}],
        "sliders": [{"x": 0.3, "len": 0.68, "y": 0.08, "currentvalue": {"visible": False},
                     "steps": [{"label": _tick(frames, k, count),
                                "method": "animate", "args": [[names[k]], dict(animation, frame={"duration": 0, "redraw": True})]}
                               for k in range(count)]}],
    }
    figure_frames = [{"name": names[k], "traces": [0, 1], "data": [_mesh(arm[k], radius), _points(ghost[k])],
                      "layout": {"annotations": [_annotation(_label(summary, frames, k))]}}
                     for k in range(count)]
    return {"data": data, "layout": layout, "frames": figure_frames}


def _tick(frames: dict, k: int, count: int) -> str:
    """The slider's label at frame k: the time (or s) at about every tenth frame, else none."""
    if k % max(count // 10, 1) and k != count - 1:
        return ""
    return f"{frames['t'][k]:.2f} s" if frames["t"] is not None else f"s {frames['s'][k]:.2f}"


def _annotation(text: str) -> dict:
    return {"text": text, "showarrow": False, "xref": "paper", "yref": "paper", "x": 0.02, "y": 0.12,
            "xanchor": "left", "font": {"family": "monospace", "size": 13}}


def _world(summary: dict, everything: np.ndarray) -> list[dict]:
    """The base, the obstacle spheres and the floor."""
    from .report import sphere_surface

    data = [{"type": "scatter3d", "mode": "markers", "name": "base", "x": [0], "y": [0], "z": [0],
             "marker": {"size": 6, "symbol": "square", "color": "black"}}]
    block = summary.get("obstacles", {})
    for i, sphere in enumerate(block.get("spheres", [])):
        x, y, z = sphere_surface(sphere["center_m"], sphere["radius_m"])
        data.append({"type": "surface", "name": "obstacle" if i == 0 else f"obstacle {i + 1}",
                     "showscale": False, "opacity": 0.5, "colorscale": [[0, "#d62728"], [1, "#d62728"]],
                     "x": x.tolist(), "y": y.tolist(), "z": z.tolist(), "showlegend": True})
    if block.get("floor_m") is not None:
        lo, hi = everything.min(0) - 0.1, everything.max(0) + 0.1
        data.append({"type": "surface", "name": "floor", "showscale": False, "opacity": 0.25,
                     "colorscale": [[0, "#8c564b"], [1, "#8c564b"]], "showlegend": True,
                     "x": [[lo[0], hi[0]], [lo[0], hi[0]]], "y": [[lo[1], lo[1]], [hi[1], hi[1]]],
                     "z": [[block["floor_m"]] * 2] * 2})
    return data


PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<script src="{bundle}"></script>
<style>html, body {{ margin: 0; height: 100%; font-family: sans-serif; }} #view {{ width: 100%; height: 100%; }}</style>
</head>
<body>
<div id="view"></div>
<script>
const figure = {figure};
const view = document.getElementById("view");
Plotly.newPlot(view, figure.data, figure.layout, {{responsive: true, displaylogo: false}})
  .then(() => Plotly.addFrames(view, figure.frames))
  .then(() => {{
    const wanted = /t=([0-9.]+)/.exec(window.location.hash);
    if (!wanted) return;
    const k = Math.round(Math.min(Math.max(parseFloat(wanted[1]), 0), 1) * (figure.frames.length - 1));
    return Plotly.animate(view, [figure.frames[k].name],
                          {{mode: "immediate", frame: {{duration: 0, redraw: true}}, transition: {{duration: 0}}}});
  }})
  .then(() => {{ window.geoplanReady = true; }});
</script>
</body>
</html>
"""
