"""Reports: figures and tables from what ``geoplan run`` wrote, one page per problem and an index.

Reads the results folder (summary.json and the CSV files), and for an arm from a robot file or
URDF that file (see _robot), so a report can be remade at any time. Figures are matplotlib
Figures on an Agg canvas (headless, no pyplot state), 1100 x 650 px. Each method keeps one
colour across every figure.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import ResultsError
from .outputs import complete_results, path_columns, read_table, trajectory_columns, write_atomic
from .timing import FINE_CHECK, FINE_MARGIN, QUICK_CHECK

COLORS = {"collocation": "#1f77b4", "shooting": "#ff7f0e", "shooting_from_collocation": "#d62728",
          "joint_linear": "#2ca02c", "straight_line": "#000000"}
LABELS = {"collocation": "geodesic (collocation)",
          "shooting": "ODE shooting (paper; joint-linear seed)",
          "shooting_from_collocation": "ODE shooting (from collocation: a check)",
          "joint_linear": "joint-linear (traditional)", "straight_line": "straight line"}
METHOD_ORDER = ("collocation", "shooting", "shooting_from_collocation", "joint_linear")
FIGSIZE, DPI = (11, 6.5), 100
FIGURES = ("joints.png", "end_effector.png", "timing.png", "deviation.png", "arm.gif", "view.html")


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png")
    tmp.replace(path)


def path_tables(folder: Path, summary: dict) -> tuple:
    """(path.csv, the shown shooting (shown_shooting), trajectory.csv or None) of ``folder``,
    checked: their columns (outputs.read_table), s from 0 to 1 and the shooting's s path.csv's,
    t from 0 to the summary's duration. A damaged file (cut short, edited) raises a ResultsError
    naming it."""
    dof = len(summary["start"])
    path_t, shot = read_table(folder / "path.csv", path_columns(dof)), shown_shooting(folder, dof)
    # a trajectory at rest (start == goal) is one row
    traj_t = read_table(folder / "trajectory.csv", trajectory_columns(dof), least=1)
    if path_t is not None:
        _check_span(folder / "path.csv", path_t["s"], "s", 1.0)
    if shot is not None and (path_t is None or not np.array_equal(shot[1]["s"], path_t["s"])):
        raise ResultsError(f"{folder / shot[0]}.csv: its s column is not path.csv's")
    if traj_t is not None and summary.get("timing", {}).get("status") == "solved":
        _check_span(folder / "trajectory.csv", traj_t["t"], "t", summary["timing"]["duration_s"])
    return path_t, shot, traj_t


def _check_span(path: Path, column: np.ndarray, name: str, end: float) -> None:
    """A ResultsError unless ``column`` rises from 0 to ``end`` (to the files' 15 digits)."""
    if column[0] != 0.0 or abs(column[-1] - end) > 1e-13 * abs(end) or np.any(np.diff(column) < 0):
        raise ResultsError(f"{path}: {name} runs from {column[0]:.15g} to {column[-1]:.15g}, "
                           f"expected a rise from 0 to {end:.15g} (a file cut short?)")


def _columns(table, prefix: str) -> np.ndarray:
    names = [n for n in table.dtype.names if n.startswith(prefix) and n[len(prefix):].isdigit()]
    return np.column_stack([table[n] for n in names])


def _robot(summary: dict, folder: Path | None = None):
    """The run's robot: built-in, or its robot file or URDF as the run named it (relative to the
    folder it ran in), found from here or, for a relative name, from a folder above the results
    ``folder`` (results/ beside problems/, reported from elsewhere), with the content the run
    read (summary.json robot_sha256) and, for a URDF, the capsule radius it planned with (which
    the problem file may override); None where there is no such file."""
    from dataclasses import replace

    from .errors import ProblemError
    from .robot import BUILTIN_ROBOTS
    from .robot_file import load_robot
    from .urdf import load_urdf

    name = summary.get("robot_file")
    if not name:
        return _as_planned(summary, BUILTIN_ROBOTS.get(summary["robot"]))
    above = [] if folder is None or Path(name).is_absolute() else Path(folder).resolve().parents
    for path in [Path(name), *(parent / name for parent in above)]:
        if not path.is_file():
            continue
        try:
            if name.endswith(".urdf"):  # the chain named by the problem file, its capsules' radius
                robot = load_urdf(path, summary["urdf"]["tip"], summary["urdf"]["base"])
                robot = replace(robot, collision_radius=summary.get("collision_radius_m", robot.collision_radius))
            else:
                robot = load_robot(path)
        except ProblemError:
            continue
        if summary.get("robot_sha256") in (None, robot.notes.get("sha256")):
            return _as_planned(summary, robot)
    return None


def _as_planned(summary: dict, robot):
    """``robot`` where its geometry is the planned arm's (summary.json robot_geometry_sha256;
    summaries before it have none), else None: a robot made or changed in Python, named as a
    built-in one or as the file it came from."""
    if robot is None or summary.get("robot_geometry_sha256") in (None, robot.geometry_sha256):
        return robot
    return None


def shown_shooting(folder: Path, dof: int):
    """(method name, its path table) of the shooting the figures and the view show: the paper's
    where it solved, else the check seeded by collocation; None when neither solved."""
    for name in ("shooting", "shooting_from_collocation"):
        if (table := read_table(folder / f"{name}.csv", path_columns(dof))) is not None:
            return name, table
    return None


def sphere_surface(centre, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, z) grids [m] of a sphere's surface, 24 x 12, for drawing an obstacle."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    c = np.asarray(centre, dtype=float)
    return c[0] + radius * np.cos(u) * np.sin(v), c[1] + radius * np.sin(u) * np.sin(v), c[2] + radius * np.cos(v)


def cube(points: np.ndarray, pad: float) -> tuple[np.ndarray, float]:
    """(centre, half side) [m] of the cube round ``points`` (m, 3), its side ``pad`` times theirs:
    equal axis scales."""
    centre = (points.max(0) + points.min(0)) / 2
    return centre, float((points.max(0) - points.min(0)).max() / 2 * pad)


def equal_axes(ax, points: np.ndarray) -> None:
    """Axes3D limits of one scale round ``points``, a cubic box, labelled in metres."""
    centre, half = cube(points, 1.05)
    for i, set_limits in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_limits(centre[i] - half, centre[i] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def joints_figure(summary, path_t, shot, out: Path) -> None:
    """Joint angles against s for every method (the paper's Fig. 3, extended)."""
    q = _columns(path_t, "q")
    n = q.shape[1]
    fig = _figure()
    cols = 3 if n > 4 else 2
    rows = -(-n // cols)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    start, goal = np.array(summary["start"]), np.array(summary["goal"])
    s = path_t["s"]
    for j in range(n):
        ax = axes[j]
        ax.plot(s, start[j] + s * (goal[j] - start[j]), color=COLORS["joint_linear"],
                label=LABELS["joint_linear"])
        ax.plot(s, q[:, j], color=COLORS["collocation"], lw=2.5, label=LABELS["collocation"])
        if shot is not None:  # (method name, its table)
            ax.plot(s, _columns(shot[1], "q")[:, j], color=COLORS[shot[0]], ls="--", lw=1.5,
                    label=LABELS[shot[0]])
        if np.ptp(q[:, j]) < 1e-6:  # a joint at rest: show its value, not rounding noise
            ax.set_ylim(q[0, j] - 0.1, q[0, j] + 0.1)
        active = j + 1 in summary["active"]
        ax.set_title(f"joint {j + 1}" + ("" if active else " (not planned: interpolated)"))
        ax.set_xlabel("path parameter s [1]")
        ax.set_ylabel(f"q{j + 1} [rad]")
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3)
    fig.suptitle(f"{summary['name']}: joint angles along the path")
    _save(fig, out)


def end_effector_figure(summary, path_t, shot, robot, out: Path) -> None:
    """End-effector paths in 3-D with the straight line and, with the ``robot`` (None: not found),
    the joint-linear path and the arm at start and goal (Fig. 4)."""
    from .kinematics import kinematics

    fig = _figure()
    ax = fig.add_subplot(projection="3d")
    xyz = np.column_stack([path_t["x"], path_t["y"], path_t["z"]])
    p0, p1 = np.array(summary["start_position_m"]), np.array(summary["goal_position_m"])
    everything = [xyz, p0[None], p1[None]]
    if robot is not None:
        kin = kinematics(robot)
        start, goal = np.array(summary["start"]), np.array(summary["goal"])
        s = np.linspace(0, 1, 201)[:, None]
        linear = kin.position_many(start + s * (goal - start))
        ax.plot(*linear.T, color=COLORS["joint_linear"], lw=1.5, label=LABELS["joint_linear"])
        everything.append(linear)
        for q, shade, name in ((start, "0.55", "arm at start"), (goal, "0.2", "arm at goal")):
            chain = kin.chain_points(q)
            ax.plot(*chain.T, color=shade, lw=4, marker="o", ms=5, alpha=0.8, label=name)
            everything.append(chain)
    ax.scatter(0, 0, 0, color="black", marker="s", s=60, label="base (joint 1)")
    for i, sphere in enumerate(summary.get("obstacles", {}).get("spheres", [])):
        c, r = np.array(sphere["center_m"]), sphere["radius_m"]
        ax.plot_surface(*sphere_surface(c, r), color="#d62728", alpha=0.35, linewidth=0,
                        label="obstacle" if i == 0 else None)
        everything.append(c[None] + r)
    ax.plot(*np.stack([p0, p1]).T, color=COLORS["straight_line"], ls=":", lw=2,
            label=LABELS["straight_line"])
    ax.plot(*xyz.T, color=COLORS["collocation"], lw=3, label=LABELS["collocation"])
    if shot is not None:
        ax.plot(shot[1]["x"], shot[1]["y"], shot[1]["z"], color=COLORS[shot[0]],
                ls="--", lw=1.5, label=LABELS[shot[0]])
    equal_axes(ax, np.vstack(everything))
    # a figure legend: the constrained layout makes room for it (a 3-D axes' own legend was clipped)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper")
    ax.set_title(f"{summary['name']}: end-effector path (equal axis scales)")
    _save(fig, out)


def timing_figure(summary, traj_t, robot, out: Path) -> None:
    """TOPP-RA profiles: joint velocities and accelerations with limits, and with the ``robot``
    (None: not found) the end-effector speed."""
    from matplotlib import colormaps

    from .kinematics import kinematics
    from .measures import tool_speeds

    timing = summary["timing"]
    t = traj_t["t"]
    qd, qdd = _columns(traj_t, "qd"), _columns(traj_t, "qdd")
    n = qd.shape[1]
    shades = colormaps["viridis"](np.linspace(0.0, 0.85, n))
    fig = _figure()
    ax_v, ax_a, ax_s = fig.subplots(3, 1, sharex=True)
    marker = "o" if len(t) == 1 else None  # a trajectory at rest is one point
    for ax, values, limits, name, unit in (
            (ax_v, qd, timing["velocity_limits"], "joint velocity", "rad/s"),
            (ax_a, qdd, timing["acceleration_limits"], "joint acceleration", "rad/s²")):
        for j in range(n):
            ax.plot(t, values[:, j], color=shades[j], marker=marker, label=f"joint {j + 1}")
        for j, limit in enumerate(limits):
            if np.abs(values[:, j]).max() > 1e-9 or len(set(limits)) > 1:
                ax.axhline(limit, color=shades[j], ls="--", lw=1)
                ax.axhline(-limit, color=shades[j], ls="--", lw=1)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    ax_v.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), title="dashed: limits")
    if robot is not None:
        kin = kinematics(robot)
        speed = tool_speeds(kin, _columns(traj_t, "q"), qd)
        ax_s.plot(t, speed, color=COLORS["collocation"], lw=2, marker=marker, label=LABELS["collocation"])
        ax_s.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_s.set_ylabel("end-effector speed [m/s]")
    ax_s.set_xlabel("time t [s]")
    ax_s.grid(alpha=0.3)
    fig.suptitle(f"{summary['name']}: TOPP-RA time-optimal retiming, "
                 f"duration {timing['duration_s']:.3f} s")
    _save(fig, out)


def deviation_figure(summary, path_t, shot, out: Path) -> None:
    """|collocation - shooting| against s per active joint, log scale; the title names the seed."""
    from matplotlib import colormaps

    q, qs = _columns(path_t, "q"), _columns(shot[1], "q")
    active = summary["active"]
    shades = colormaps["viridis"](np.linspace(0.0, 0.85, q.shape[1]))
    fig = _figure()
    ax = fig.add_subplot()
    for j in active:
        diff = np.maximum(np.abs(q[:, j - 1] - qs[:, j - 1]), 1e-17)
        ax.semilogy(path_t["s"], diff, color=shades[j - 1], label=f"joint {j}")
    ax.axhline(1e-6, color="0.4", ls=":", label="1e-6 rad")
    ax.set_xlabel("path parameter s [1]")
    ax.set_ylabel("|collocation − shooting| [rad]")
    ax.set_ylim(bottom=1e-17)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    seed = "seeded by the joint-linear slope" if shot[0] == "shooting" else "seeded by collocation: a check"
    ax.set_title(f"{summary['name']}: collocation minus ODE shooting\n({seed}; "
                 "endpoints agree exactly; floor 1e-17 shown)")
    _save(fig, out)


# The unit of the length in each metric (sqrt_energy).
METRIC_UNITS = {"arc_length": " (the end-effector's length, m)",
                "pose": " (m, rotations weighted by rotation_weight m/rad)",
                "kinetic_energy": " (sqrt(kg) m)", "joint_space": " (rad)"}
# Why refinement stopped (summary.json mesh.stopped), as the report says it.
STOPPED = {"max_intervals": ": the mesh reached collocation.max_intervals",
           "max_rounds": ": 12 re-solves were done",
           "stagnation": ": a re-solve cut the estimate by less than 4",
           "joint_limit": ": its largest part sits where the path meets a joint limit, which halving "
                          "resolves slowly; there the estimate can understate the error (the path "
                          "leaves the limit at a mesh node)",
           "limit_contact": ": the estimate is within it but does not count, as the path rides a joint "
                            "limit and leaves it at a mesh node, an error the estimate does not see",
           "singular": ": its largest part sits next to a rank loss of the metric, where the path "
                       "approximates a limit that no mesh resolves (turning in place on an axis, or "
                       "a stretched elbow); there the estimate can understate the error",
           "solve_failed": ": a re-solve on a refined mesh failed",
           "not_refined": " (collocation.refine is false)",
           "lower_bound": " (sqrt(energy / the straight line's) - 1 + 1e-14 for rounding, as no path's "
                          "energy is lower)"}


def residual_hint(summary: dict) -> str:
    """What makes the geodesic-equation residual large on this problem: a joint limit the path
    rides, and where the summary has them, obstacles, turns in place on an axis and a rank loss
    of the metric next to the path (mesh.stopped "singular"); and where the residual is largest,
    the condition number of the metric there (compare.residual_and_where)."""
    held = ["rides a joint limit"] + ["wraps round an obstacle"] * ("obstacles" in summary) + [
        "turns in place on an axis"] * bool(summary.get("passages")) + [
        "passes next to a rank loss of the metric"] * (summary.get("mesh", {}).get("stopped") == "singular")
    *first, last = held
    hint = "0 for a free geodesic; large where the path " + (f"{', '.join(first)} or " if first else "") + last
    row = summary.get("methods", {}).get("collocation", {})
    if row.get("metric_condition_at_residual") is not None:
        hint += (", or where an ill-conditioned metric magnifies the discretisation error; largest at "
                 f"s = {row['geodesic_residual_s']:.4g}, where G + eps I has condition number "
                 f"{row['metric_condition_at_residual']:.2g}")
    return hint


def _passages_hint(summary: dict) -> str:
    """Where an arc-length plan stopped refining next to a rank loss with collocation.passages
    off: how to plan the limit, where that is a turn in place on a joint's axis."""
    if (summary.get("mesh", {}).get("stopped") != "singular" or summary["metric"] != "arc_length"
            or summary["collocation"].get("passages", True)):
        return ""
    return ("; where that limit is a turn in place on a joint's axis, `collocation.passages: true` "
            "plans it (passages.py)")


def _fmt(value, digits=6, unit=""):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}{unit}"


def comparison_rows(summary: dict) -> list[list[str]]:
    """Rows of the per-problem table: method, length, ratio, endpoint error, solve time, duration."""
    methods, line = summary.get("methods", {}), summary["straight_line_m"]
    rows = []
    for name in METHOD_ORDER:
        if name not in methods:
            continue
        m = methods[name]
        length = m.get("path_length_m")
        ratio = length / line if length is not None and line > 0 else None
        endpoint = m.get("endpoint_error_rad", 0.0)
        solve = m.get("solve_time_s")
        status = m.get("status", "")
        clearance = m.get("min_clearance_m")
        enters = clearance is not None and clearance < 0  # a compared path ignores obstacles
        rows.append([LABELS[name] + (f" ({status})" if status == "failed" else "")
                     + (f" (enters an obstacle by {-clearance:.3g} m)" if enters else ""),
                     _fmt(length, 7, " m"), _fmt(ratio, 8), _fmt(endpoint, 3, " rad"),
                     _fmt(None if solve is None else 1e3 * solve, 4, " ms"),
                     _fmt(m.get("duration_s"), 4, " s")])
    return rows


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def problem_report(folder: Path) -> Path:
    """Write ``folder``/report.md and its figures from the files ``geoplan run`` wrote there; a
    damaged CSV file there raises a ResultsError before anything is written, and so does a
    summary.json whose values the page cannot use (edited by hand: a text where a number was)."""
    summary = json.loads((folder / "summary.json").read_text())
    try:
        return _write_report(folder, summary)
    except ResultsError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as error:
        raise ResultsError(f"{folder / 'summary.json'}: cannot be reported ({type(error).__name__}: "
                           f"{error}): not as geoplan writes it") from error


def _write_report(folder: Path, summary: dict) -> Path:
    """problem_report's work."""
    path_t, shot, traj_t = path_tables(folder, summary)
    # an earlier report's page and figures go first: a page that fails below (a hand-edited
    # summary) leaves no report.md beside the figures it made
    for name in ("report.md", *FIGURES):
        (folder / name).unlink(missing_ok=True)
    lines = [f"# {summary['name']}", ""]
    if summary.get("description"):
        lines += [summary["description"], ""]
    lines += [f"Robot `{summary['robot']}`, metric `{summary['metric']}`, active joints "
              f"{summary['active']}; status **{summary['status']}**: {summary['message']}.", ""]
    if summary["status"] != "solved":
        lines += ["## What failed", "",
                  f"- collocation: IPOPT returned `{summary['solver_status']}` after "
                  f"{summary['iterations']} iterations ({summary['starts_converged']} of "
                  f"{summary['starts_tried']} initial guesses converged)."]
        if "timing" in summary and summary["timing"]["status"] != "solved":
            lines.append(f"- retiming: {summary['timing']['message']}")
        lines += ["", "The figures below show the solver's last iterate, not a solution.", ""]
    lines += ["## Comparison", "",
              f"Straight line from p(start) to p(goal): {summary['straight_line_m']:.7f} m "
              "(no path can be shorter).", "",
              _table(["method", "end-effector length", "ratio to straight line", "endpoint error",
                      "solve time", "duration after retiming"], comparison_rows(summary)), ""]
    methods = summary.get("methods", {})
    facts = [f"- sqrt(energy) {_fmt(summary['sqrt_energy'], 7)}: the path's length in the "
             f"`{summary['metric']}` metric{METRIC_UNITS.get(summary['metric'], '')}, which it equals "
             + ("when the path runs at constant speed in the metric (as a minimiser of the energy does)"
                if not summary.get("passages") else
                "when the path runs at constant speed in the metric; it exceeds it here, as the tool "
                "rests while the path turns in place"),
             f"- largest joint-limit violation on a dense resample: "
             f"{_fmt(summary['max_limit_violation_rad'], 3, ' rad')}"]
    mesh = summary.get("mesh")
    if mesh and mesh.get("error_estimate") is not None:
        bounded = mesh.get("stopped") == "lower_bound"
        facts.append(f"- mesh: {mesh['intervals']} intervals after {mesh['refinements']} refinements "
                     f"(from {summary['collocation']['intervals']}); "
                     + ("relative error of the length at most" if bounded else
                        "estimated relative error of the length")
                     + f" {mesh['error_estimate']:.1e}, "
                     + ("within" if mesh["tolerance_met"] else "**not within**") + " the tolerance"
                     + STOPPED.get(mesh.get("stopped"), "") + _passages_hint(summary))
    for passage in summary.get("passages", []):
        facts.append(f"- turns in place: joint {passage['joint']} by {passage['turn_rad']:.4f} rad at "
                     f"({', '.join(f'{x:.4f}' for x in passage['point_m'])}) m on its axis, where the "
                     f"metric is singular, for s from {passage['s'][0]:.3f} to {passage['s'][1]:.3f} (the "
                     "trajectory comes to rest at both ends of the turn)")
    if "collocation" in methods:
        facts.append(f"- geodesic-equation residual of the collocation path: "
                     f"{_fmt(methods['collocation']['geodesic_residual'], 3)} ({residual_hint(summary)})")
    for name in ("shooting", "shooting_from_collocation"):
        if name not in methods:
            continue
        block, label = methods[name], LABELS[name]
        if block["status"] == "solved":
            facts.append(f"- {label}: largest deviation from collocation "
                         f"{block['max_deviation_rad']:.3g} rad; {block['message']}")
            if block.get("max_limit_violation_rad", 0) > 0:
                facts.append(f"- **the shooting geodesic leaves the joint limits** by up to "
                             f"{block['max_limit_violation_rad']:.3g} rad: the ODE knows no limits, "
                             "so it is not a feasible plan here")
        else:
            facts.append(f"- {label} failed: {block['message']}")
    if "obstacles" in summary:
        block = summary["obstacles"]
        bound = block.get("clearance_bound_m")
        proof = (f"proven >= {bound:.3g} m for every s" if bound is not None and bound >= 0
                 else "not proven between the checks")
        floor = "no floor" if block["floor_m"] is None else f"floor {block['floor_m']} m"
        count = block["count"]
        facts.append(f"- obstacles: {count} sphere{'' if count == 1 else 's'}, {floor}; smallest "
                     f"clearance of the link capsules (radius {block['collision_radius_m']} m) on the "
                     f"dense check {block['min_clearance_m']:.4g} m ({proof}; margin "
                     f"{block['margin_m']:.3g} m)"
                     + (f", along the retimed trajectory {block['trajectory_min_clearance_m']:.4g} m"
                        if "trajectory_min_clearance_m" in block else "")
                     + ". The ODE shooting and the joint-linear path ignore obstacles"
                     + "".join(f"; {LABELS[name]}: smallest clearance {methods[name]['min_clearance_m']:.4g} m"
                               for name in METHOD_ORDER[1:]
                               if "min_clearance_m" in methods.get(name, {})))
    if "timing" in summary and summary["timing"]["status"] == "solved":
        timing = summary["timing"]
        ratios = (f"velocity {timing['max_velocity_ratio']:.4f}, acceleration "
                  f"{timing['max_acceleration_ratio']:.4f} (exact, from their closed forms along the spline)")
        if "max_torque_ratio" in timing:
            ratios += (f", torque {timing['max_torque_ratio']:.4f} (at the torque check's samples: "
                       f"{QUICK_CHECK} in every segment of TOPP-RA's grid, {FINE_CHECK} where within "
                       f"{FINE_MARGIN:.0%} of a limit)")
        facts.append(f"- retiming: largest |value| / limit: {ratios}")
    robot = _robot(summary, folder)  # for every figure, the motion and the view
    if summary.get("robot_file") and robot is None:
        facts.append(f"- **the arm is not drawn** (no motion, no 3-D view, no arm in the figures): its robot "
                     f"file {summary['robot_file']} is not found from {Path.cwd()} or above {folder} with "
                     "the content and the geometry the run planned with; report from the folder `geoplan run` "
                     "ran in (an arm changed in Python after its file was read is not drawn)")
    elif robot is None:
        facts.append(f"- **the arm is not drawn** (no motion, no 3-D view, no arm in the figures): robot "
                     f"`{summary['robot']}` was made or changed in Python, and is not a built-in arm or a "
                     "file the report can read")
    lines += facts + ["", "## Figures", ""]
    from .animation import write_animation_for
    from .view import write_view_for

    if write_animation_for(folder, summary, robot) is not None:
        lines += ["### The motion", "", "![The arm moving along the plan](arm.gif)", ""]
    if write_view_for(folder, summary, robot) is not None:
        lines += ["[Open the interactive 3-D view](view.html) (view.html: orbit, pan, zoom, play, "
                  "scrub, the joint-linear ghost; works offline).", ""]
    figures = [("joints.png", "Joint angles along the path", joints_figure, (summary, path_t, shot)),
               ("end_effector.png", "End-effector path", end_effector_figure, (summary, path_t, shot, robot))]
    if traj_t is not None:
        figures.append(("timing.png", "TOPP-RA profiles", timing_figure, (summary, traj_t, robot)))
    if shot is not None:
        figures.append(("deviation.png", f"Collocation minus {LABELS[shot[0]]}",
                        deviation_figure, (summary, path_t, shot)))
    for name, title, draw, args in figures:
        draw(*args, folder / name)
        lines += [f"### {title}", "", f"![{title}]({name})", ""]
    report = folder / "report.md"
    write_atomic(report, "\n".join(lines))
    return report


def index_rows(summaries: list[dict]) -> list[list[str]]:
    """Rows of the index: name (linked to its report), robot, metric, status, straight line,
    length, ratio, duration, solve time, its 3-D view (linked)."""
    rows = []
    for s in summaries:
        duration = s.get("timing", {}).get("duration_s")
        rows.append([f"[{s['name']}]({s['name']}/report.md)", s["robot"], s["metric"], s["status"],
                     _fmt(s["straight_line_m"], 7, " m"), _fmt(s["path_length_m"], 7, " m"),
                     _fmt(s["length_ratio"], 8), _fmt(duration, 4, " s"),
                     _fmt(1e3 * s["solve_time_s"], 4, " ms"), f"[view]({s['name']}/view.html)"])
    return rows


def report(results: Path) -> tuple[list[Path], list[str]]:
    """Write the report of every complete result under ``results`` (outputs.complete_results)
    and the index ``results``/README.md. Returns (the reports, a line for each result left out,
    saying why)."""
    results = Path(results)
    found, left_out = complete_results(results)
    pages, reported = [], []
    for folder, summary in found:
        try:
            pages.append(problem_report(folder))
        except ResultsError as error:  # a damaged CSV file
            left_out.append(str(error))
        else:
            reported.append((folder, summary))
    write_index(results, reported)
    return pages, left_out


def write_index(results: Path, found: list | None = None) -> Path:
    """Write ``results``/README.md: one row per complete result (``found``, as
    outputs.complete_results gives them; None: read them)."""
    summaries = [summary for _, summary in (complete_results(results)[0] if found is None else found)]
    header = ["problem", "robot", "metric", "status", "straight line", "path length", "ratio",
              "duration", "solve time", "3-D view"]
    text = "\n".join([
        "# geoplan results", "",
        "Written by `geoplan report` (or `geoplan run ... --report`); each problem links its report "
        "and its interactive 3-D view (view.html, offline: plotly.min.js next to this index).", "",
        _table(header, index_rows(summaries)), ""])
    write_atomic(Path(results) / "README.md", text)
    return Path(results) / "README.md"
