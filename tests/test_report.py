"""Reports: pages, figures and index from the results folder."""

import json
import re
import shutil
import struct

import numpy as np
import pytest
import yaml

import geoplan
from conftest import PAPER_FILE, ROOT, paper_document
from geoplan.cli import main


def png_size(path):
    """(width, height) of a PNG from its IHDR chunk, or of a GIF from its header; fails on
    anything else."""
    data = path.read_bytes()[:24]
    if data[:6] == b"GIF89a":
        return struct.unpack("<HH", data[6:10])
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    """The paper problem and a failing one (torque limit below gravity), run with --report."""
    root = tmp_path_factory.mktemp("reports")
    problems = root / "problems"
    problems.mkdir()
    (problems / "paper.yaml").write_text(PAPER_FILE.read_text())
    weak = paper_document(name="weak", timing={"torque": True, "torque_limits": [9.5, 0.5, 6, 2, 1]})
    (problems / "weak.yaml").write_text(yaml.safe_dump(weak))
    assert main(["run", str(problems), "--out", str(root / "results"), "--report"]) == 3
    return root / "results"


def test_every_page_and_image_exists(reported):
    """README.md and each report.md exist; every image they link (the figures, the animation) is
    a PNG or GIF of >= 800 x 500 px, and each page links its view.html, which exists."""
    index = (reported / "README.md").read_text()
    pages = re.findall(r"\]\(([^)]+/report\.md)\)", index)
    assert sorted(pages) == ["weak/report.md", "youbot_paper/report.md"]
    for page in pages:
        text = (reported / page).read_text()
        images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
        assert images
        for image in images:
            width, height = png_size(reported / page.split("/")[0] / image)
            assert width >= 800 and height >= 500
        assert "(arm.gif)" in text and "(view.html)" in text
        assert (reported / page.split("/")[0] / "view.html").exists()
    assert (reported / "plotly.min.js").stat().st_size > 1e6


def test_paper_page_has_all_four_figures(reported):
    text = (reported / "youbot_paper" / "report.md").read_text()
    for name in ("joints.png", "end_effector.png", "timing.png", "deviation.png"):
        assert f"({name})" in text


def test_index_numbers_equal_the_summaries(reported):
    """Each index row's numbers are the summary's, to the 7 significant digits printed; the index
    names no command it was not written by (it said `geoplan run problems/ --report` for any folder)."""
    index = (reported / "README.md").read_text()
    assert "problems/" not in index and "Written by `geoplan report`" in index
    for name in ("youbot_paper", "weak"):
        summary = json.loads((reported / name / "summary.json").read_text())
        row = next(line for line in index.splitlines() if line.startswith(f"| [{name}]"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1:4] == [summary["robot"], summary["metric"], summary["status"]]
        number = lambda text: float(text.split()[0])  # noqa: E731
        assert number(cells[4]) == pytest.approx(summary["straight_line_m"], rel=1e-6)
        assert number(cells[5]) == pytest.approx(summary["path_length_m"], rel=1e-6)
        assert number(cells[6]) == pytest.approx(summary["length_ratio"], rel=1e-7)
        assert number(cells[8]) == pytest.approx(1e3 * summary["solve_time_s"], rel=1e-3)
        duration = summary["timing"]["duration_s"]  # null where the retiming failed
        assert cells[7] == "–" if duration is None else number(cells[7]) == pytest.approx(duration, rel=1e-3)
    weak = json.loads((reported / "weak" / "summary.json").read_text())
    assert weak["timing"]["duration_s"] is None and weak["non_finite"]["timing.duration_s"] == "nan"


def test_every_summary_is_strict_json(reported):
    """summary.json, of a solved and of a failed run, parses with NaN and Infinity refused."""
    def refuse(constant):
        raise ValueError(f"{constant} in summary.json")

    for name in ("youbot_paper", "weak"):
        json.loads((reported / name / "summary.json").read_text(), parse_constant=refuse)


def test_failed_problem_page_says_what_failed(reported):
    """A failed run still gets a page: status failed, the retiming's reason, the figures it has."""
    text = (reported / "weak" / "report.md").read_text()
    assert "status **failed**" in text and "## What failed" in text
    assert "retiming: TOPP-RA" in text
    assert "(joints.png)" in text and "(timing.png)" not in text


def test_report_command_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results" in capsys.readouterr().err


def test_report_command_on_one_problems_results(tmp_path, capsys):
    """`geoplan report DIR` of `geoplan run FILE --out DIR`: DIR/report.md with the figures its
    page links; with DIR's summary.json unreadable, exit 2 and one line naming it."""
    out = tmp_path / "one"
    assert main(["run", str(PAPER_FILE), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert capsys.readouterr().out == f"report {out / 'report.md'}\n"
    page = (out / "report.md").read_text()
    assert "# youbot_paper" in page
    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", page)
    assert "arm.gif" in images and "joints.png" in images
    for image in images:
        png_size(out / image)
    (out / "summary.json").write_text("{")
    assert main(["report", str(out)]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: {out / 'summary.json'}: unreadable")


def test_reports_leave_out_damaged_csv_files_and_say_which(reported, tmp_path, capsys):
    """Copies of the paper's results, each with one CSV file damaged (cut mid-line, emptied,
    its header alone, a column renamed): `geoplan report` exits 0 with the intact copy's page
    and index row and one note per damaged copy naming the file and why, and writes nothing in
    those; `geoplan report` of one damaged copy exits 2 with one line naming the file."""

    out = tmp_path / "out"
    for name in "abcde":
        shutil.copytree(reported / "youbot_paper", out / name)
        (out / name / "report.md").unlink()
    text = (out / "a" / "path.csv").read_text()
    (out / "a" / "path.csv").write_text(text[: text.index("\n", 2000) - 5])
    (out / "b" / "trajectory.csv").write_text("")
    (out / "c" / "shooting.csv").write_text(text.splitlines()[0] + "\n")
    (out / "d" / "path.csv").write_text(text.replace(",q5,", ",q6,", 1))
    why = {"a/path.csv": "s runs from 0 to 0.07, expected a rise from 0 to 1", "b/trajectory.csv": "unreadable (",
           "c/shooting.csv": "0 rows, expected at least 2", "d/path.csv": "columns s,q1,q2,q3,q4,q6,x,y,z, expected"}
    before = {file: file.stat().st_mtime_ns for file in out.rglob("*")}
    assert main(["report", str(out)]) == 0
    said = capsys.readouterr()
    assert said.out.startswith("1 reports")
    notes = said.err.splitlines()
    assert len(notes) == 4, said.err
    for note, (file, reason) in zip(notes, why.items()):
        assert note.startswith(f"geoplan: note: {out / file}: {reason}"), note
        assert note.endswith("; left out of the reports"), note
    assert (out / "e" / "report.md").is_file()
    for name in "abcd":
        assert not (out / name / "report.md").exists()
        assert all(file.stat().st_mtime_ns == before[file] for file in (out / name).iterdir())
    assert (out / "README.md").read_text().count("[youbot_paper](") == 1
    assert main(["report", str(out / "a")]) == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"geoplan: error: {out / 'a' / 'path.csv'}: s runs"), said
    assert not (out / "a" / "report.md").exists()


def test_a_robot_file_is_found_from_another_folder_or_said_missing(tmp_path, monkeypatch, capsys):
    """`geoplan report` of planar3r's results (its robot file named relative to the folder
    `geoplan run` ran in) from another folder: the robot file is found above the results, with
    the content the run read, so the page shows the motion as the committed one does; with the
    robot file edited, or gone, the page says the arm is not drawn and there is no motion."""

    repo = tmp_path / "repo"
    shutil.copytree(ROOT / "results" / "planar3r", repo / "results" / "planar3r")
    (repo / "problems" / "robots").mkdir(parents=True)
    robot_file = repo / "problems" / "robots" / "planar3r.yaml"
    shutil.copyfile(ROOT / "problems" / "robots" / "planar3r.yaml", robot_file)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    folder = repo / "results" / "planar3r"
    assert main(["report", str(folder)]) == 0
    page = (folder / "report.md").read_text()
    assert page == (ROOT / "results" / "planar3r" / "report.md").read_text()
    assert "arm.gif" in page and (folder / "view.html").exists()
    for change in ("edit", "remove"):
        if change == "edit":
            robot_file.write_text(robot_file.read_text().replace("collision_radius: 0.03", "collision_radius: 0.04"))
        else:
            robot_file.unlink()
        assert main(["report", str(folder)]) == 0
        page = (folder / "report.md").read_text()
        assert "**the arm is not drawn**" in page and "problems/robots/planar3r.yaml is not found" in page, change
        assert "arm.gif" not in page and not (folder / "arm.gif").exists() and not (folder / "view.html").exists()
    capsys.readouterr()


def test_an_arm_changed_in_python_is_not_drawn_as_another(tmp_path, monkeypatch):
    """A result planned in Python for a youBot with a tool 5 cm longer, still named youbot, and
    for a youBot renamed: their reports say the arm is not drawn and make no motion or view
    (before, the first drew the built-in youBot's arm along a path planned for another, and the
    second left the motion out without a word); the built-in youBot itself is drawn."""
    from dataclasses import replace

    problem = replace(geoplan.load_problem(PAPER_FILE), compare=(), timing=None, intervals=12, refine=False)
    longer = replace(geoplan.YOUBOT, home=geoplan.YOUBOT.home + np.outer([0, 0, 1, 0], [0, 0, 0, 0.05]))
    arms = {"longer": longer, "renamed": replace(geoplan.YOUBOT, name="my_arm"), "youbot": geoplan.YOUBOT}
    assert longer.geometry_sha256 != geoplan.YOUBOT.geometry_sha256
    assert replace(geoplan.YOUBOT, velocity_limits=geoplan.YOUBOT.velocity_limits / 2).geometry_sha256 == \
        geoplan.YOUBOT.geometry_sha256  # limits are not drawn
    for name, arm in sorted(arms.items(), key=lambda item: item[0] != "youbot"):  # the youBot's first
        geoplan.write_results(geoplan.plan(replace(problem, name=name, robot=arm)), tmp_path / name)
        monkeypatch.setenv("GEOPLAN_JIT", "0")  # the two new arms' functions interpreted, not compiled
    assert main(["report", str(tmp_path)]) == 0
    for name in ("longer", "renamed"):
        page = (tmp_path / name / "report.md").read_text()
        assert f"**the arm is not drawn** (no motion, no 3-D view, no arm in the figures): robot `{arms[name].name}` " \
               "was made or changed in Python" in page, name
        assert not (tmp_path / name / "arm.gif").exists() and not (tmp_path / name / "view.html").exists()
    assert "not drawn" not in (tmp_path / "youbot" / "report.md").read_text()
    assert (tmp_path / "youbot" / "arm.gif").is_file() and (tmp_path / "youbot" / "view.html").is_file()


def test_the_residual_line_names_what_holds_the_path():
    """The report's geodesic-residual line names joint limits always, and obstacles, turns in
    place and a rank loss next to the path where the summary has them (the obstacle problem's
    residual, 1.3, was put down to a joint limit it does not touch), and the metric's condition
    number where the residual peaks (youbot_pose's, 0.018, was put down to a joint limit)."""
    from geoplan.report import residual_hint

    assert residual_hint({}) == "0 for a free geodesic; large where the path rides a joint limit"
    assert residual_hint({"obstacles": {}, "passages": []}).endswith("rides a joint limit or wraps round an obstacle")
    assert residual_hint({"obstacles": {}, "passages": [{}]}).endswith(
        "rides a joint limit, wraps round an obstacle or turns in place on an axis")
    assert residual_hint({"mesh": {"stopped": "singular"}}).endswith(
        "rides a joint limit or passes next to a rank loss of the metric")
    assert residual_hint({"mesh": {"stopped": "tolerance"}}).endswith("rides a joint limit")
    where = {"methods": {"collocation": {"geodesic_residual_s": 0.9995, "metric_condition_at_residual": 16100.2}}}
    assert residual_hint(where).endswith("rides a joint limit, or where an ill-conditioned metric magnifies the "
                                         "discretisation error; largest at s = 0.9995, where G + eps I has "
                                         "condition number 1.6e+04")


def test_the_obstacle_line_counts_spheres_and_says_no_floor(tmp_path):
    """The report's obstacle line: "1 sphere" or "2 spheres", and "no floor" where there is none
    (it said "1 sphere(s), floor None m")."""
    from geoplan.report import problem_report

    out = tmp_path / "youbot_obstacle"
    shutil.copytree(ROOT / "results" / "youbot_obstacle", out)
    for name in ("report.md", "arm.gif", "view.html"):
        (out / name).unlink(missing_ok=True)
    summary = json.loads((out / "summary.json").read_text())
    assert _obstacle_line(problem_report(out)).startswith("- obstacles: 1 sphere, floor -0.1 m; smallest clearance")
    summary["obstacles"].update(floor_m=None, count=2)
    (out / "summary.json").write_text(json.dumps(summary))
    assert _obstacle_line(problem_report(out)).startswith("- obstacles: 2 spheres, no floor; smallest clearance")


def _obstacle_line(page) -> str:
    return next(line for line in page.read_text().splitlines() if line.startswith("- obstacles:"))


def test_a_plan_at_rest_is_reported(tmp_path):
    """start == goal: the run writes a one-row trajectory at rest, and its report reads it (it
    refused fewer than 2 rows) with a geodesic residual of 0 (it was 9e15: rounding over a speed
    of 1e-14)."""
    q = [0.0, 0.5, 1.0, 1.5, 0.0]
    (tmp_path / "rest.yaml").write_text(yaml.safe_dump(paper_document(name="rest", start=q, goal=q, timing={})))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "rest.yaml"), "--out", str(out), "--report"]) == 0
    assert len((out / "trajectory.csv").read_text().splitlines()) == 2  # the header and one row
    page = (out / "report.md").read_text()
    assert "- geodesic-equation residual of the collocation path: 0 (0 for a free geodesic; " in page
    assert "largest at" not in page


def test_committed_results_cover_every_problem():
    """results/ holds a folder with a report for every shipped problem file."""
    for problem in sorted((ROOT / "problems").glob("*.yaml")):
        name = geoplan.load_problem(problem).name
        assert (ROOT / "results" / name / "summary.json").exists(), name
        assert (ROOT / "results" / name / "report.md").exists(), name


def test_csv_text_is_numpys():
    """The CSV writer prints exactly what np.savetxt(fmt="%.15g") would, but -0.0 as 0."""
    import io

    from geoplan.outputs import csv_text

    rng = np.random.default_rng(3)
    rows = rng.normal(size=(50, 4)) * 10.0 ** rng.integers(-12, 12, size=(50, 4))
    rows[0] = [0.0, -0.0, 1.0, np.pi]
    buffer = io.StringIO()
    np.savetxt(buffer, rows + 0.0, delimiter=",", fmt="%.15g", header="a,b,c,d", comments="")
    text = csv_text(["a", "b", "c", "d"], rows)
    assert text == buffer.getvalue() and text.splitlines()[1] == "0,0,1,3.14159265358979"


def test_a_plan_stopped_next_to_an_axis_says_how_to_plan_the_limit():
    """youbot_several_minima's refinement stops next to the joint-1 axis (mesh.stopped
    "singular"; with collocation.passages it turns in place there, 1.8e-4 m shorter): its
    report names the switch; with the switch on, or at the line's bound, it does not."""
    from geoplan.report import _passages_hint

    summary = json.loads((ROOT / "results" / "youbot_several_minima" / "summary.json").read_text())
    assert summary["mesh"]["stopped"] == "singular"
    assert "`collocation.passages: true`" in _passages_hint(summary)
    assert "`collocation.passages: true`" in (ROOT / "results" / "youbot_several_minima" / "report.md").read_text()
    summary["collocation"]["passages"] = True
    assert _passages_hint(summary) == ""
    paper = json.loads((ROOT / "results" / "youbot_paper" / "summary.json").read_text())
    assert paper["mesh"]["stopped"] == "lower_bound" and _passages_hint(paper) == ""
