"""One table of a results folder: summary.csv, a row per problem, rebuilt from the summaries.

``geoplan run`` writes it after every run of a folder and ``geoplan table RESULTS_DIR`` rebuilds
it; its rows come from ``<name>/summary.json`` alone, so it always agrees with them.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .outputs import write_atomic

# (column, how to read it from a summary): the columns, in its order
COLUMNS = (
    ("name", lambda s: s["name"]),
    ("robot", lambda s: s["robot"]),
    ("metric", lambda s: s["metric"]),
    ("status", lambda s: s["status"]),
    ("straight_line_m", lambda s: s["straight_line_m"]),
    ("path_length_m", lambda s: s["path_length_m"]),
    ("length_ratio", lambda s: s["length_ratio"]),
    ("sqrt_energy", lambda s: s["sqrt_energy"]),
    ("max_limit_violation_rad", lambda s: s["max_limit_violation_rad"]),
    ("duration_s", lambda s: s.get("timing", {}).get("duration_s")),
    ("solve_time_s", lambda s: s["solve_time_s"]),
    ("starts_tried", lambda s: s["starts_tried"]),
    ("starts_converged", lambda s: s["starts_converged"]),
    ("shooting_status", lambda s: s.get("methods", {}).get("shooting", {}).get("status")),
    ("problem_sha256", lambda s: s.get("problem_sha256")),
)


def write_table(folder) -> Path:
    """Write ``folder``/summary.csv from every ``folder/<name>/summary.json`` (sorted by name;
    an empty cell where a value does not apply, such as a duration without timing)."""
    folder = Path(folder)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([name for name, _ in COLUMNS])
    for file in sorted(folder.glob("*/summary.json")):
        try:
            summary = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # not a complete result (summary.json is written last)
        writer.writerow(["" if (value := read(summary)) is None else _cell(value) for _, read in COLUMNS])
    path = folder / "summary.csv"
    write_atomic(path, out.getvalue())
    return path


def _cell(value) -> str:
    return "%.15g" % value if isinstance(value, float) else str(value)
