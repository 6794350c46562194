"""One table of a results folder: summary.csv, a row per problem, rebuilt from the summaries.

``geoplan run`` writes it after every run of a folder and ``geoplan table RESULTS_DIR`` rebuilds
it; its rows come from the complete results' ``<name>/summary.json`` alone, so it always agrees
with them.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .outputs import complete_results, write_atomic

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


def write_table(folder) -> tuple[Path, int, list[str]]:
    """Write ``folder``/summary.csv, a row for every complete result ``folder/<name>/`` (sorted
    by name; outputs.complete_results) from its summary.json, an empty cell where a value does
    not apply (such as a duration without timing). Returns (its path, its rows, a line for each
    result left out, saying why)."""
    folder = Path(folder)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([name for name, _ in COLUMNS])
    found, left_out = complete_results(folder)
    for _, summary in found:
        writer.writerow(["" if (value := read(summary)) is None else _cell(value) for _, read in COLUMNS])
    path = folder / "summary.csv"
    write_atomic(path, out.getvalue())
    return path, len(found), left_out


def _cell(value) -> str:
    return "%.15g" % value if isinstance(value, float) else str(value)
