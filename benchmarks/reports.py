"""Report generation per problem (report.md and figures, arm.gif, view.html), into benchmarks/results.md.

    python benchmarks/reports.py    # about a minute: every shipped problem, three times
"""

from __future__ import annotations

import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from run import write_section  # noqa: E402

from geoplan.animation import write_animation  # noqa: E402
from geoplan.report import problem_report  # noqa: E402
from geoplan.view import write_view  # noqa: E402


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="geoplan-reports-"))
    names = sorted(p.parent.name for p in (ROOT / "results").glob("*/summary.json"))
    stages = {"report.md, its figures, arm.gif and view.html (problem_report)": problem_report,
              "arm.gif alone": write_animation, "view.html alone": write_view}
    times = {label: {} for label in stages}
    for name in names:
        shutil.copytree(ROOT / "results" / name, work / name)
        for label, stage in stages.items():
            runs = []
            for _ in range(3):
                clock = time.perf_counter()
                stage(work / name)
                runs.append(time.perf_counter() - clock)
            times[label][name] = statistics.median(runs)
    shutil.rmtree(work)
    rows = []
    for label, per in times.items():
        worst = max(per, key=per.get)
        target = "<= 5 s" if label.startswith("report.md") else ""
        met = "" if not target else ("yes" if per[worst] <= 5 else "no")
        rows.append(f"| {label}: slowest problem ({worst}; median of 3) | {per[worst]:.3g} s | {target} | {met} |")
        rows.append(f"| {label}: median over the {len(per)} shipped problems | {statistics.median(per.values()):.3g} s | | |")
    header = (f"## Reports ({platform.processor() or platform.machine()}, {platform.system()}, "
              f"{os.cpu_count()} cores; a process that has drawn one report already; `python benchmarks/reports.py`)")
    write_section("\n".join([header, "", "| measure | median | target | met |", "|---|---|---|---|", *rows]))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
