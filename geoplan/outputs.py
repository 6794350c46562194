"""Writing a result's files (summary.json, path.csv, shooting CSVs, trajectory.csv and .yaml) atomically.

Each file goes to a temporary name and is renamed; summary.json comes last.

A folder written here only ever holds complete files: an interrupted or killed run leaves the
previous complete file or none, an earlier run's summary.json is removed before the new files
are written, and files of an earlier run that this run does not write are removed. The files are not forced to disk (no fsync): that guards against a power cut, not an
interrupt, and costs a sweep of many problems several per cent of its time.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .errors import is_number, short

OWNED_FILES = ("summary.json", "path.csv", "shooting.csv", "shooting_from_collocation.csv", "trajectory.csv",
               "trajectory.yaml")
SHOOTINGS = ("shooting", "shooting_from_collocation")  # methods whose solved paths get a CSV


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as error:  # named by the file meant, not the temporary one
        raise OSError(error.errno, error.strerror, str(path)) from None
    finally:
        tmp.unlink(missing_ok=True)


def csv_text(header: list[str], rows: np.ndarray) -> str:
    """CSV with a header line and rows printed to 15 significant digits (np.savetxt's text), a
    rounded -0.0 as 0."""
    line = ",".join(["%.15g"] * len(header)) + "\n"
    rows = np.asarray(rows, dtype=float) + 0.0  # -0.0 + 0.0 is 0.0
    return ",".join(header) + "\n" + "".join(line % tuple(row) for row in rows.tolist())


def path_columns(dof: int) -> list[str]:
    """The columns of path.csv and the shooting CSVs: s, q1..qn [rad], x, y, z [m]."""
    return ["s", *[f"q{j + 1}" for j in range(dof)], "x", "y", "z"]


def trajectory_columns(dof: int) -> list[str]:
    """The columns of trajectory.csv: t [s], q1..qn [rad], qd1..qdn [rad/s], qdd1..qdn [rad/s^2]."""
    return ["t", *[f"{prefix}{j + 1}" for prefix in ("q", "qd", "qdd") for j in range(dof)]]


def path_table(result, path=None) -> tuple[list[str], np.ndarray]:
    """path.csv's columns (path_columns) and rows, of ``path`` (default the planned one)."""
    s, q, xyz = result.samples(path=path)
    return path_columns(q.shape[1]), np.column_stack([s, q, xyz])


def trajectory_table(trajectory) -> tuple[list[str], np.ndarray]:
    """trajectory.csv's columns (trajectory_columns) and its rows."""
    return trajectory_columns(trajectory.positions.shape[1]), np.column_stack(
        [trajectory.times, trajectory.positions, trajectory.velocities, trajectory.accelerations])


def read_table(path: Path, columns: list[str], least: int = 2) -> np.ndarray | None:
    """The CSV file at ``path`` as a structured array (None: there is none), when it has exactly
    ``columns`` and at least ``least`` rows of them, else a ResultsError naming the file and why
    (a truncated copy, an edited file)."""
    import warnings

    from .errors import ResultsError

    path = Path(path)
    if not path.is_file():
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy only warns of an empty file
            table = np.genfromtxt(path, delimiter=",", names=True)
    except (ValueError, UserWarning) as error:
        raise ResultsError(f"{path}: unreadable ({' '.join(str(error).split())})") from None
    if list(table.dtype.names or ()) != columns:
        found = ",".join(table.dtype.names or ())
        raise ResultsError(f"{path}: columns {found}, expected {','.join(columns)}")
    table = np.atleast_1d(table)  # one row reads as a 0-d array
    if table.ndim != 1 or len(table) < least:
        raise ResultsError(f"{path}: {table.size} rows, expected at least {least}")
    return table


def joint_trajectory_text(trajectory, joint_names) -> str:
    """trajectory.yaml: the rows of trajectory.csv as a ROS 2 trajectory_msgs/JointTrajectory
    (header, joint_names, points with positions, velocities, accelerations, effort and
    time_from_start {sec, nanosec}), in YAML flow lists; numbers to 15 significant digits, each
    with a decimal point so that YAML 1.1 readers (PyYAML) read floats too."""
    lines = ["header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}",
             "joint_names: [" + ", ".join(joint_names) + "]", "points:"]
    for t, q, qd, qdd in zip(trajectory.times, trajectory.positions, trajectory.velocities,
                             trajectory.accelerations):
        nanoseconds = int(round(float(t) * 1e9))
        lines += [f"  - positions: {_flow(q)}", f"    velocities: {_flow(qd)}",
                  f"    accelerations: {_flow(qdd)}", "    effort: []",
                  f"    time_from_start: {{sec: {nanoseconds // 10**9}, nanosec: {nanoseconds % 10**9}}}"]
    return "\n".join(lines) + "\n"


def _flow(values) -> str:
    return "[" + ", ".join(_yaml_float(v) for v in np.asarray(values).tolist()) + "]"


def _yaml_float(value: float) -> str:
    text = "%.15g" % (value + 0.0)  # + 0.0: -0.0 (a joint at rest, rounded) is written 0.0
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + ("e" + exponent if exponent else "")


def write_results(result, folder) -> Path:
    """Write the files of ``result`` into ``folder`` (created if needed): summary.json, path.csv,
    shooting.csv and shooting_from_collocation.csv (when those methods solved) and
    trajectory.csv and trajectory.yaml (ROS 2, when retimed); files of these names
    that this result has not are removed (see the module docstring). A folder that cannot be
    written (a file in the way, a full disk) raises an OutputError naming it and why."""
    from .errors import OutputError, instance_of
    from .result import Result

    instance_of("write_results: result", result, Result, "geoplan.plan(problem)")
    folder = Path(folder)
    try:
        _write_files(result, folder)
    except OSError as error:
        raise OutputError(f"{folder}: cannot write the results there ({error.strerror or error})") from None
    return folder


def _write_files(result, folder: Path) -> None:
    """write_results' files, in the order that keeps the folder incomplete until the last."""
    folder.mkdir(parents=True, exist_ok=True)
    summary = json.dumps(result.summary(), indent=2, allow_nan=False) + "\n"
    files = {
        "path.csv": csv_text(*path_table(result)),
        **{f"{name}.csv": csv_text(*path_table(result, path))
           for name, path in result.alternatives.items() if name in SHOOTINGS},
    }
    if result.trajectory is not None and result.trajectory.solved:
        files["trajectory.csv"] = csv_text(*trajectory_table(result.trajectory))
        files["trajectory.yaml"] = joint_trajectory_text(result.trajectory, result.problem.robot.names)
    # An earlier run's summary goes first: until the new one lands, last, the folder is
    # incomplete, never new files beside an old summary (a write that fails, a full disk).
    (folder / "summary.json").unlink(missing_ok=True)
    for name, text in files.items():
        write_atomic(folder / name, text)
    for name in OWNED_FILES:
        if name not in files:
            (folder / name).unlink(missing_ok=True)
    write_atomic(folder / "summary.json", summary)


# Keys of every summary.json (Result.summary) that the table, the index and a report's first lines read
SUMMARY_KEYS = ("name", "robot", "metric", "active", "status", "message", "straight_line_m", "path_length_m",
                "length_ratio", "sqrt_energy", "max_limit_violation_rad", "solve_time_s", "starts_tried",
                "starts_converged")


_number = lambda v: v is None or is_number(v)  # noqa: E731
_count = lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0  # noqa: E731
# (test, what it allows) of each of SUMMARY_KEYS' values: a hand-edited summary of other kinds
# is left out, as one that lacks a key (its report's arithmetic failed with a TypeError, exit 1)
_KINDS = {
    **dict.fromkeys(("name", "robot", "metric", "status", "message"), (lambda v: isinstance(v, str), "text")),
    "active": (lambda v: isinstance(v, list) and all(_count(j) for j in v), "a list of joint numbers"),
    **dict.fromkeys(("straight_line_m", "path_length_m", "length_ratio", "sqrt_energy", "max_limit_violation_rad",
                     "solve_time_s"), (_number, "a number or null")),
    **dict.fromkeys(("starts_tried", "starts_converged"), (_count, "a whole number")),
}


def current_summary(folder, problem, report: bool = False) -> dict | None:
    """The summary of ``folder``'s results when they are complete results (complete_summary) of
    ``problem`` from this geoplan, else None: the hashes of the problem file, the robot file and
    the limits file, and the version of this run, and with ``report`` its report.md."""
    from . import __version__

    expected = dict(problem.input_sha256, geoplan_version=__version__)
    summary, _ = complete_summary(folder)
    if summary is None or expected["problem_sha256"] is None or any(
            summary.get(key) != value for key, value in expected.items()):
        return None
    return summary if not report or (Path(folder) / "report.md").is_file() else None


def complete_summary(folder) -> tuple[dict | None, str]:
    """(``folder``/summary.json, "") when it reads as a JSON object and the files it implies are
    there (path.csv; trajectory.csv and .yaml when retimed), else (None, why not)."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, "incomplete (no summary.json)"
    except (OSError, ValueError) as error:
        return None, f"unreadable ({type(error).__name__}: {error})"
    if not isinstance(summary, dict):
        return None, "not a JSON object"
    if lacking := [key for key in SUMMARY_KEYS if key not in summary]:
        return None, f"not a geoplan summary (no {', '.join(lacking)})"
    if wrong := next((key for key in SUMMARY_KEYS if not _KINDS[key][0](summary[key])), None):
        return None, f"not a geoplan summary ({wrong}: got {short(summary[wrong])}, {_KINDS[wrong][1]})"
    needed = ["path.csv"]
    if isinstance(timing := summary.get("timing"), dict) and timing.get("status") == "solved":
        needed += ["trajectory.csv", "trajectory.yaml"]
    missing = [name for name in needed if not (folder / name).is_file()]
    return (None, f"incomplete (no {', '.join(missing)})") if missing else (summary, "")


def complete_results(results) -> tuple[list[tuple[Path, dict]], list[str]]:
    """(folder, summary) of every complete result ``results``/<name>/ (sorted by name; see
    complete_summary), and a line for each other folder there holding a summary.json, saying
    why it is left out."""
    found, left_out = [], []
    for file in sorted(Path(results).glob("*/summary.json")):
        summary, why = complete_summary(file.parent)
        if summary is None:
            left_out.append(f"{file}: {why}")
        else:
            found.append((file.parent, summary))
    return found, left_out
