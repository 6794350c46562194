"""Sweeps: the summary table, resuming, and a real dask.distributed cluster on loopback that
loses a worker."""

import csv
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import PAPER_FILE
from geoplan.cli import main
from geoplan.robot import YOUBOT


def random_problem_files(folder, count, seed=0, **changes):
    """``count`` paper-like problem files (joints 1-3 uniform within 95 % of their ranges, joint
    4 at pi/2, joint 5 at 0) in ``folder``."""
    template = yaml.safe_load(PAPER_FILE.read_text())
    template.update(changes)
    template = {key: value for key, value in template.items() if value is not None}
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        start, goal = (rng.uniform(YOUBOT.lower * 0.95, YOUBOT.upper * 0.95) for _ in range(2))
        start[3:], goal[3:] = (np.pi / 2, 0), (np.pi / 2, 0)
        doc = dict(template, name=f"random_{i:03d}", start=start.tolist(), goal=goal.tolist(),
                   description=f"Random paper-like youBot problem {i} (seed {seed})")
        (folder / f"random_{i:03d}.yaml").write_text(yaml.safe_dump(doc))
    return folder


PLANNING_ONLY = {"compare": [], "timing": None, "multistart": False}


def table_rows(folder):
    with open(folder / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_summary_table_has_a_row_per_problem_from_its_summary(tmp_path, capsys):
    """A run of a folder writes summary.csv: one row per problem with the issue's columns, each
    cell the summary's value (15 digits), the problem file's hash its sha256; `geoplan table`
    rebuilds the same file from the summaries."""
    import hashlib

    problems = random_problem_files(tmp_path / "problems", 6, **PLANNING_ONLY)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out), "--jobs", "1"]) in (0, 3)
    rows = table_rows(out)
    assert [r["name"] for r in rows] == [f"random_{i:03d}" for i in range(6)]
    assert list(rows[0]) == ["name", "robot", "metric", "status", "straight_line_m", "path_length_m",
                             "length_ratio", "sqrt_energy", "max_limit_violation_rad", "duration_s",
                             "solve_time_s", "starts_tried", "starts_converged", "shooting_status",
                             "problem_sha256"]
    for row in rows:
        summary = json.loads((out / row["name"] / "summary.json").read_text())
        assert float(row["path_length_m"]) == pytest.approx(summary["path_length_m"], rel=1e-14)
        assert row["status"] == summary["status"] and int(row["starts_tried"]) == summary["starts_tried"]
        assert row["duration_s"] == "" and row["shooting_status"] == ""  # no timing, no shooting
        digest = hashlib.sha256((problems / f"{row['name']}.yaml").read_bytes()).hexdigest()
        assert row["problem_sha256"] == digest == summary["problem_sha256"]
    written = (out / "summary.csv").read_text()
    (out / "summary.csv").unlink()
    assert main(["table", str(out)]) == 0
    assert (out / "summary.csv").read_text() == written


def test_table_and_reports_leave_out_broken_results_and_say_why(tmp_path, capsys):
    """Of 5 results, one with an unreadable summary.json, one whose summary is not geoplan's and
    one without its path.csv: `geoplan table` and `geoplan report` exit 0 with the 2 complete
    ones (rows, reports, index rows) and one note each for the 3 others, naming the file and why."""
    problems = random_problem_files(tmp_path / "problems", 5, **PLANNING_ONLY)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out), "--jobs", "1"]) in (0, 3)
    capsys.readouterr()
    (out / "random_000" / "summary.json").write_text("{broken")
    (out / "random_001" / "summary.json").write_text('{"name": "random_001"}')
    (out / "random_002" / "path.csv").unlink()
    why = {"random_000": "unreadable (JSONDecodeError", "random_001": "not a geoplan summary (no robot, metric, active",
           "random_002": "incomplete (no path.csv)"}
    for command, where, count in (("table", "the table", f"{out / 'summary.csv'}: 2 rows"),
                                  ("report", "the reports", "2 reports")):
        assert main([command, str(out)]) == 0
        said = capsys.readouterr()
        assert said.out.startswith(count), said.out
        notes = said.err.splitlines()
        assert len(notes) == 3, said.err
        for note, (name, reason) in zip(notes, why.items()):
            assert note.startswith(f"geoplan: note: {out / name / 'summary.json'}: {reason}"), note
            assert note.endswith(f"; left out of {where}")
    assert [row["name"] for row in table_rows(out)] == ["random_003", "random_004"]
    index = (out / "README.md").read_text()
    assert "[random_003]" in index and "[random_004]" in index and "[random_00" not in index.replace(
        "[random_003]", "").replace("[random_004]", "")
    assert all((out / f"random_00{i}" / "report.md").is_file() for i in (3, 4))
    assert not any((out / f"random_00{i}" / "report.md").exists() for i in (0, 1, 2))


def test_a_summary_edited_to_other_kinds_of_values_is_left_out_and_said(tmp_path, capsys):
    """A summary.json edited by hand: a text where the table's path_length_m number was is left
    out of the table and the reports, the key named; a block the page reads (mesh) made other
    than geoplan writes it is left out of the reports, and `geoplan report` of that result alone
    exits 2 in one line (both were an internal error, exit 1, from the report's arithmetic)."""
    problems = random_problem_files(tmp_path / "problems", 3, **PLANNING_ONLY)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out), "--jobs", "1"]) in (0, 3)
    capsys.readouterr()
    for name, changes in (("random_000", {"path_length_m": "abc"}), ("random_001", {"mesh": {"error_estimate": "abc"}})):
        file = out / name / "summary.json"
        file.write_text(json.dumps(dict(json.loads(file.read_text()), **changes)))
    assert main(["table", str(out)]) == 0
    said = capsys.readouterr()
    assert said.err.splitlines() == [f"geoplan: note: {out / 'random_000' / 'summary.json'}: not a geoplan summary "
                                     "(path_length_m: got 'abc', a number or null); left out of the table"]
    assert [row["name"] for row in table_rows(out)] == ["random_001", "random_002"]
    assert main(["report", str(out)]) == 0
    notes = capsys.readouterr().err.splitlines()
    assert len(notes) == 2 and notes[0].endswith("(path_length_m: got 'abc', a number or null); left out of the reports")
    assert notes[1].startswith(f"geoplan: note: {out / 'random_001' / 'summary.json'}: cannot be reported (")
    assert notes[1].endswith("not as geoplan writes it; left out of the reports")
    assert [p.parent.name for p in sorted(out.glob("*/report.md"))] == ["random_002"]
    (out / "random_001" / "report.md").write_text("an earlier report")
    assert main(["report", str(out / "random_001")]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: {out / 'random_001' / 'summary.json'}: cannot be reported")
    assert not (out / "random_001" / "report.md").exists()  # not an earlier page beside new figures


def test_table_of_one_problems_results_says_what_a_table_reads(tmp_path, capsys):
    """`geoplan table DIR` of one problem's results (`geoplan run FILE --out DIR`): exit 2, one
    line saying a table is of a folder of results, and no summary.csv."""
    import shutil

    from conftest import ROOT

    shutil.copytree(ROOT / "results" / "youbot_paper", tmp_path / "one")
    assert main(["table", str(tmp_path / "one")]) == 2
    said = capsys.readouterr().err.splitlines()
    assert said == [f"geoplan: error: {tmp_path / 'one'}: no results to tabulate (no <name>/summary.json); "
                    "it holds one problem's results, and a table is of a folder of them, as 'geoplan run DIR' writes"]
    assert not (tmp_path / "one" / "summary.csv").exists()


def test_resume_skips_current_results_and_plans_the_rest(tmp_path, capsys):
    """--resume on a finished folder plans nothing (no file is rewritten) and says it skipped all;
    after deleting 5 result folders, and editing one problem file, it plans exactly those 6."""
    problems = random_problem_files(tmp_path / "problems", 12, **PLANNING_ONLY)
    out = tmp_path / "out"
    first = main(["run", str(problems), "--out", str(out), "--jobs", "1"])
    capsys.readouterr()
    written = {p: p.stat().st_mtime_ns for p in out.glob("*/*")}
    assert main(["run", str(problems), "--out", str(out), "--jobs", "1", "--resume"]) == first
    said = capsys.readouterr().out
    assert "skipped 12 of 12" in said and "solved, end-effector" not in said
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*")} == written
    import shutil

    for i in range(5):
        shutil.rmtree(out / f"random_{i:03d}")
    edited = problems / "random_011.yaml"
    edited.write_text(edited.read_text() + "# edited\n")
    main(["run", str(problems), "--out", str(out), "--jobs", "1", "--resume"])
    said = capsys.readouterr().out
    assert "skipped 6 of 12" in said
    planned = sorted(line.split(":")[0] for line in said.splitlines() if ": solved," in line)
    failed_lines = [line for line in said.splitlines() if ": failed" in line]
    assert len(planned) + len(failed_lines) <= 6
    assert set(planned) <= {f"random_{i:03d}" for i in (0, 1, 2, 3, 4, 11)}
    assert len(table_rows(out)) == 12


def test_resume_plans_again_a_problem_whose_limits_file_changed(tmp_path, capsys):
    """A problem's timing.limits_file is an input too: --resume keeps its results while the
    file is unchanged, and retimes it once the file's limits change (before, the trajectory
    of the old limits was kept)."""
    problems = tmp_path / "problems"
    problems.mkdir()
    doc = dict(yaml.safe_load(PAPER_FILE.read_text()), compare=[], multistart=False)
    doc["timing"] = {"limits_file": "limits/joint_limits.yaml"}
    (problems / "paper.yaml").write_text(yaml.safe_dump(doc))
    limits = problems / "limits" / "joint_limits.yaml"
    limits.parent.mkdir()
    entry = "{has_velocity_limits: true, max_velocity: %s, has_acceleration_limits: true, max_acceleration: 2.0}"
    limits.write_text("joint_limits:\n" + "".join(f"  joint{j}: {entry % 1.5}\n" for j in range(1, 6)))
    out = tmp_path / "out"

    def duration(*options):
        assert main(["run", str(problems), "--out", str(out), "--jobs", "1", *options]) == 0
        said = capsys.readouterr().out
        return json.loads((out / "youbot_paper" / "summary.json").read_text())["timing"]["duration_s"], said

    first, _ = duration()
    again, said = duration("--resume")
    assert "skipped 1 of 1" in said and again == first
    limits.write_text(limits.read_text().replace("max_velocity: 1.5", "max_velocity: 0.1"))
    slower, said = duration("--resume")
    assert "skipped 0 of 1" in said and slower > 2 * first


def test_resume_plans_again_a_result_of_a_problem_changed_in_python(tmp_path, capsys):
    """A problem loaded from a file and changed in Python (dataclasses.replace keeps its
    source_sha256) writes no problem_sha256: its results are not the file's, and --resume of the
    file plans it again (before, they were skipped as the file's, at 12 intervals)."""
    from dataclasses import replace

    import geoplan

    problems = random_problem_files(tmp_path / "problems", 1, **PLANNING_ONLY)
    file, out = problems / "random_000.yaml", tmp_path / "out"
    loaded = geoplan.load_problem(file)
    assert loaded.input_sha256["problem_sha256"] == loaded.source_sha256 is not None
    coarser = replace(loaded, intervals=12, refine=False)
    geoplan.write_results(geoplan.plan(coarser), out / "random_000")
    summary = json.loads((out / "random_000" / "summary.json").read_text())
    assert summary["problem_sha256"] is None and summary["mesh"]["intervals"] == 12
    assert main(["run", str(problems), "--out", str(out), "--jobs", "1", "--resume"]) == 0
    assert "skipped 0 of 1" in capsys.readouterr().out
    assert json.loads((out / "random_000" / "summary.json").read_text())["problem_sha256"] == loaded.source_sha256


FAULTS = """
import resource, numpy as np
from geoplan.cluster import _untrimmed_malloc
def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(100):
        array = np.ones(1 << 17)  # 1 MB, every page written
        del array
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(faults(), _untrimmed_malloc(), faults(), faults())
"""


def test_a_worker_under_a_dask_nanny_maps_large_arrays_once():
    """A dask nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, under which glibc maps every
    array above 128 kB anew and faults in each of its pages (256 a MB); cluster._untrimmed_malloc,
    which every cluster task calls, stops that: 100 arrays of 1 MB cost 25,600 page faults before (seen: 25,700)
    and almost none after (seen: 0)."""
    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    out = subprocess.run([sys.executable, "-c", FAULTS], capture_output=True, text=True, env=env, check=True)
    before, was_set, _, after = out.stdout.split()
    if was_set != "True":
        pytest.skip("not glibc: no mallopt")
    assert int(before) >= 100 * 200 and int(after) <= 100, out.stdout


distributed = pytest.importorskip("distributed", reason="dask.distributed (the [cluster] extra) runs sweeps on clusters")


def _start(args, env):
    return subprocess.Popen([sys.executable, "-m", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)


def test_a_loopback_cluster_that_loses_a_worker_completes_the_sweep(tmp_path):
    """50 problems through a dask scheduler and 2 workers on loopback, started here: one worker is
    killed (SIGKILL) once 5 problems are done; its problems run again on the other, and the run
    ends with 50 complete result folders, a 50-row summary.csv and exit 0 or 3 (some random
    problems may fail to solve: a result, not a loss)."""
    problems = random_problem_files(tmp_path / "problems", 50, seed=5)  # the paper's settings: ~0.2 s each
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="1", PYTHONUNBUFFERED="1")
    scheduler_file = tmp_path / "scheduler.json"
    processes = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                         "--no-dashboard", "--scheduler-file", str(scheduler_file)], env)]
    try:
        for _ in range(300):
            if scheduler_file.exists() and json.loads(scheduler_file.read_text() or "{}").get("address"):
                break
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [_start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                           "--no-dashboard", "--host", "127.0.0.1"], env) for _ in range(2)]
        processes += workers
        out = tmp_path / "out"
        run = subprocess.Popen([sys.executable, "-m", "geoplan.cli", "run", str(problems), "--out", str(out),
                                "--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env)
        deadline = time.time() + 300
        while len(list(out.glob("*/summary.json"))) < 5 and run.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        assert run.poll() is None, run.communicate()
        os.killpg(workers[0].pid, signal.SIGKILL)
        stdout, stderr = run.communicate(timeout=300)
        assert run.returncode in (0, 3), stderr
        assert stdout.startswith(f"dask: scheduler {address}, "), stdout[:200]
        assert "failed on the cluster" not in stderr
        folders = sorted(p.parent.name for p in out.glob("*/summary.json"))
        assert folders == [f"random_{i:03d}" for i in range(50)]
        assert all((out / name / "path.csv").is_file() for name in folders)
        assert len(table_rows(out)) == 50
    finally:
        for process in processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def test_a_local_cluster_runs_the_sweep_and_says_where(tmp_path, capsys, monkeypatch):
    """--scheduler local --jobs 2: a local dask cluster of 2 workers plans every problem, and the
    run's first line names its scheduler and workers (and, where bokeh is installed, which dask's
    dashboard needs, the dashboard's link; not here)."""
    from geoplan import cluster

    monkeypatch.setattr(cluster, "_has", lambda module: False)
    problems = random_problem_files(tmp_path / "problems", 4, **PLANNING_ONLY)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out), "--scheduler", "local", "--jobs", "2"]) in (0, 3)
    first = capsys.readouterr().out.splitlines()[0]
    assert re.fullmatch(r"dask: scheduler tcp://127\.0\.0\.1:\d+, 2 workers", first), first
    assert sorted(p.parent.name for p in out.glob("*/summary.json")) == [f"random_{i:03d}" for i in range(4)]
    assert len(table_rows(out)) == 4


def test_resume_with_nothing_left_starts_no_cluster(tmp_path, capsys, monkeypatch):
    """--resume --scheduler local on a finished folder skips every problem and starts no dask
    cluster, and says so (before, it started one, 1-2 s, and named its scheduler)."""
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    problems = random_problem_files(tmp_path / "problems", 2, **PLANNING_ONLY)
    out = tmp_path / "out"
    first = main(["run", str(problems), "--out", str(out), "--jobs", "1"])
    capsys.readouterr()
    monkeypatch.setattr(distributed, "LocalCluster", no_cluster)
    monkeypatch.setattr(distributed, "Client", no_cluster)
    assert main(["run", str(problems), "--out", str(out), "--resume", "--scheduler", "local"]) == first
    said = capsys.readouterr().out.splitlines()
    assert said[0].startswith("resume: skipped 2 of 2 problems") and said[1] == "dask: nothing to solve, no cluster started"


@pytest.mark.parametrize("address", ["bogus", "http://host:8786", "tcp://host:port", ""])
def test_a_malformed_scheduler_address_is_invalid_input(tmp_path, capsys, address):
    """--scheduler with an address dask cannot parse: exit 2, one line naming the option, the
    value and what is allowed, and nothing written (dask's own answer was a ValueError, exit 1)."""
    problems = random_problem_files(tmp_path / "problems", 2, **PLANNING_ONLY)
    out = tmp_path / "out"
    assert main(["run", str(problems), "--out", str(out), "--scheduler", address]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: --scheduler {address or repr('')}: ")
    assert "local" in said[0] and "tcp://" in said[0]
    assert not out.exists()


@pytest.mark.parametrize("host", ["127.0.0.1", "nosuchhost.invalid"])
def test_no_scheduler_at_a_well_formed_address_is_said_at_once(tmp_path, capsys, host):
    """--scheduler at a port nothing listens on (a loopback port just freed), or at an unknown
    host: exit 2 in one line that says why, well before dask's 10 s connect timeout."""
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    problems = random_problem_files(tmp_path / "problems", 2, **PLANNING_ONLY)
    out, address = tmp_path / "out", f"tcp://{host}:{port}"
    clock = time.monotonic()
    assert main(["run", str(problems), "--out", str(out), "--scheduler", address]) == 2
    assert time.monotonic() - clock < 5
    said = capsys.readouterr().err.splitlines()
    why = "refused" if host == "127.0.0.1" else "unknown host"
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: --scheduler {address}: no scheduler answers (")
    assert why in said[0] and not out.exists()
