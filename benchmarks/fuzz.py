"""Fuzzing `geoplan run` with problem files: every exit code is 0, 2 or 3, and every exit 2 is one line.

    python benchmarks/fuzz.py [--count 1000] [--seed 0]

Each file is a shipped problem file with 1 to 3 mutations: new random start and goal inside the
youBot's limits, a key's value swapped for another type or an out-of-range number, a line of malformed
YAML (list or mapping keys, deep nesting, alias bombs, tabs, unclosed brackets, unknown tags), or
a random printable line. Each runs in this process through the CLI's `main`, with the problems
that stay valid solved (multistart off, 10 intervals, so that a run takes minutes, not hours).
Prints the count of each exit code and writes the table to benchmarks/results.md.

    python benchmarks/fuzz.py --robots [--count 900] [--seed 0]

fuzzes robot files instead: a shipped robot file or URDF (youbot.yaml, planar3r.yaml, ur5.urdf)
with 1 to 3 of its numbers (a URDF's attribute values) swapped for NaN, infinities, 1e308, 0,
negative, empty or malformed values, checked and, where valid, planned by a paper-like problem
(10 intervals, no comparisons, torque retiming) with the functions interpreted (GEOPLAN_JIT=0:
each mutated arm would compile its own).

    python benchmarks/fuzz.py --results [--count 100] [--seed 0]

fuzzes results folders: a copy of a shipped result (youbot_paper, youbot_obstacle,
youbot_through_axis, ur5, youbot_joint_limit) whose summary.json has 1 or 2 values swapped for
text, null, lists, mappings, 1e308 and the like, then `geoplan report` of it and `geoplan table`
of its folder: each exit must be 0 or 2, and an exit 2 one line.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import random
import re
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if "--robots" in sys.argv:  # before geoplan is imported: each mutated arm would compile its own functions
    os.environ["GEOPLAN_JIT"] = "0"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from geoplan.cli import main  # noqa: E402
from run import write_section  # noqa: E402

VALUES = ["[1, 2]", "{a: 1}", "-1", "0", "1e400", "1.0e-300", "nan", ".inf", "true", "'text'", "null", "[]",
          "[0, 0, 0, 0, 0, 0, 0]", "pi/0", "2*pi", "[pi, pi, pi, pi, pi]", "1e-8", "-1.0e+9", "~", "!!binary aGk="]
LINES = ["[1, 2]: 3", "? {a: 1}\n: 3", "start: " + "[" * 1500 + "]" * 1500, "timing:\n" + "".join("  " * i + "k:\n" for i in range(1, 60)),
         "\n".join(["b0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"] + [f"b{i}: &b{i} [" + ", ".join([f"*b{i - 1}"] * 9) + "]" for i in range(1, 10)]),
         "\tname: x", "start: [0, 1, 1", "name: !!python/object/apply:os.system [ls]", "goal: *nowhere", "%YAML 9.9",
         "---\n---", "- a", "collocation: {intervals: 0}", "timing: {velocity: [0, 0, 0, 0, 0]}", "obstacles: [{center: [0, 0, 0.1], radius: 0.05}]",
         "floor: 0.3", "metric: pose", "active: [5]", "active: [1, 1, 2]", "rotation_weight: 0.5"]
SETTINGS = "\nmultistart: false\ncollocation: {intervals: 10}\n"
LIMITS = [(-2.95, 2.95), (-1.13, 1.57), (-2.64, 2.55), (-1.79, 1.79), (-2.92, 2.92)]


def mutate(text: str, rng: random.Random) -> str:
    """``text`` with 1 to 3 mutations (see the module docstring)."""
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        at = rng.randrange(len(lines) + 1)
        kind = rng.random()
        if kind < 0.4:  # new start and goal inside the youBot's limits: most stay valid
            for key in ("start", "goal"):
                lines = [f"{key}: {[round(rng.uniform(lo, hi) * 0.9, 3) for lo, hi in LIMITS]}"
                         if line.startswith(f"{key}: [") else line for line in lines]
        elif kind < 0.7 and at < len(lines) and ":" in lines[at]:
            key = lines[at].split(":")[0]
            lines[at] = f"{key}: {rng.choice(VALUES)}"
        elif kind < 0.93:
            lines.insert(at, rng.choice(LINES))
        else:
            lines.insert(at, "".join(rng.choice("abc: [],{}-#&*!|>'\"%@`0123456789.\t ") for _ in range(rng.randint(1, 30))))
    return "\n".join(lines) + "\n"


def _exit(*commands: list[str]) -> tuple[int, str]:
    """(the exit code of the CLI's ``commands`` run in turn while each exits 0, their stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        for command in commands:
            code = main(command)
            if code:
                break
    return code, err.getvalue()


class Tally:
    """The exit codes of a fuzzing run counted by key, its exits 2 of more than one line on
    stderr, and its exits outside ``allowed``, each printed with what ran."""

    def __init__(self, allowed: tuple[int, ...]):
        self.allowed, self.codes, self.not_one_line, self.bad = allowed, Counter(), [], 0

    def add(self, key, code: int, err: str, what: str, shown: str = "") -> None:
        self.codes[key] += 1
        if code == 2 and len(err.strip().splitlines()) != 1:
            self.not_one_line.append(what)
        if code not in self.allowed:
            self.bad += 1
            print(f"exit {code} on {what}:\n{shown}{err}", file=sys.stderr)

    def finish(self, lines: list[str]) -> None:
        """Add the counts of the exits outside ``allowed`` and of the exits 2 of more than one line
        to the section, print it, write it into results.md, and exit 1 where either is not 0."""
        allowed = ", ".join(map(str, self.allowed[:-1])) + f" or {self.allowed[-1]}"
        lines += ["", f"Exit codes other than {allowed}: {self.bad}. Exits 2 with more than one line on stderr: "
                      f"{len(self.not_one_line)}."]
        print("\n".join(lines))
        write_section("\n".join(lines))
        sys.exit(1 if self.bad or self.not_one_line else 0)


def main_(count: int, seed: int) -> None:
    rng = random.Random(seed)
    texts = [p.read_text() for p in sorted((ROOT / "problems").glob("*.yaml"))]
    tally = Tally((0, 2, 3))
    with tempfile.TemporaryDirectory() as folder:
        for i in range(count):
            text = mutate(rng.choice(texts), rng)
            if "multistart" not in text and "collocation" not in text:
                text += SETTINGS
            path = Path(folder) / "problems" / f"f{i:04d}.yaml"
            path.parent.mkdir(exist_ok=True)
            path.write_text(text, encoding="utf-8")
            code, err = _exit(["run", str(path), "--out", str(Path(folder) / "out" / f"f{i:04d}")])
            tally.add(code, code, err, path.name, shown=text + "\n")
    lines = [f"## Fuzzing geoplan run ({count} mutated problem files, seed {seed}; {platform.machine()}, "
             f"{platform.system()}; `python benchmarks/fuzz.py`)", "",
             "| exit code | files |", "|---|---|"]
    lines += [f"| {code} | {n} |" for code, n in sorted(tally.codes.items())]
    tally.finish(lines)


ROBOT_VALUES = ["nan", "-1", "0", "1e308", "-1e308", "abc", "[]", "{}", "[1, 2]", "true", "null", "1e-300",
                "pi/0", "-0", "3.0e+400", "'1'", ".inf", ".nan"]
URDF_VALUES = ["nan", "-1", "0", "1e308", "abc", "", "1 2", "inf", "-inf", "1e-300", "0 0", "1 0 0 0"]
ROBOT_PROBLEMS = {  # the problem that reads each robot file, from robots/
    "youbot.yaml": "robot: robots/youbot.yaml\nstart: [0, 0.5, 1, 1.57, 0]\ngoal: [0.1, 0.2, 0.3, 1.57, 0]\n"
                   "timing: {torque: true}\n",
    "ur5.urdf": "robot: {urdf: robots/ur5.urdf, tip: tool0}\nstart: [0, -1, 1, 0, 0, 0]\n"
                "goal: [0.2, -0.8, 0.9, 0, 0, 0]\ntiming: {torque: true}\n",
    "planar3r.yaml": "robot: robots/planar3r.yaml\nstart: [0, 0.5, 1]\ngoal: [0.1, 0.2, 0.3]\n",
}


def mutate_robot(name: str, text: str, rng: random.Random) -> str:
    """``text`` of robot file ``name`` with 1 to 3 of its numbers (attribute values) swapped."""
    for _ in range(rng.randint(1, 3)):
        if name.endswith(".urdf"):
            value = rng.choice(list(re.finditer(r'="([^"]*)"', text)))
            text = text[:value.start(1)] + rng.choice(URDF_VALUES) + text[value.end(1):]
        else:
            value = rng.choice(list(re.finditer(r"(?<![A-Za-z_])-?\d+(\.\d+)?(e-?\d+)?|pi/\d+", text)))
            text = text[:value.start()] + rng.choice(ROBOT_VALUES) + text[value.end():]
    return text


def robots_(count: int, seed: int) -> None:
    rng = random.Random(seed)
    shipped = {name: (ROOT / "problems" / "robots" / name).read_text() for name in ROBOT_PROBLEMS}
    tally = Tally((0, 2, 3))
    with tempfile.TemporaryDirectory() as folder:
        for i in range(count):
            name = rng.choice(sorted(shipped))
            case = Path(folder) / f"r{i:04d}"
            (case / "robots").mkdir(parents=True)
            (case / "robots" / name).write_text(mutate_robot(name, shipped[name], rng))
            problem = case / "p.yaml"
            problem.write_text(f"name: r{i:04d}\nmetric: arc_length\nactive: [1, 2, 3]\ncompare: []\n"
                               f"collocation: {{intervals: 10}}\n{ROBOT_PROBLEMS[name]}")
            code, err = _exit(["check", str(problem)], ["run", str(problem), "--out", str(case / "out"), "--jobs", "1"])
            tally.add(code, code, err, f"{name} {i}")
    lines = [f"## Fuzzing robot files ({count} mutated youbot.yaml, planar3r.yaml and ur5.urdf, seed {seed}; "
             f"{platform.machine()}, {platform.system()}; `python benchmarks/fuzz.py --robots`)", "",
             "Each checked by `geoplan check`, and where valid planned by `geoplan run` (exit 3: a mutated "
             "torque or velocity limit that TOPP-RA cannot meet).", "",
             "| exit code | files |", "|---|---|"]
    lines += [f"| {code} | {n} |" for code, n in sorted(tally.codes.items())]
    tally.finish(lines)


RESULT_VALUES = ["abc", None, [], {}, -1, 0, 1e308, -1e308, True, [1, "a"], {"a": 1}, 0.5, "", 10**30]
FUZZED_RESULTS = ("youbot_paper", "youbot_obstacle", "youbot_through_axis", "ur5", "youbot_joint_limit")


def _leaves(node, path=()):
    """The paths (keys and indices) of ``node``'s values, a list of plain values counting once too."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, path + (key,))
    elif isinstance(node, list) and node and not isinstance(node[0], (dict, list)):
        yield path
        for i in range(len(node)):
            yield path + (i,)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, path + (i,))
    else:
        yield path


def results_(count: int, seed: int) -> None:
    import json
    import shutil

    rng = random.Random(seed)
    tally = Tally((0, 2))
    with tempfile.TemporaryDirectory() as folder:
        for i in range(count):
            name = rng.choice(FUZZED_RESULTS)
            case = Path(folder) / f"s{i:04d}"
            shutil.copytree(ROOT / "results" / name, case / name)
            file = case / name / "summary.json"
            summary = json.loads(file.read_text())
            paths = list(_leaves(summary))
            for _ in range(rng.randint(1, 2)):
                *parents, last = rng.choice(paths)
                node = summary
                for key in parents:
                    node = node[key]
                if isinstance(node, (dict, list)) and (last in node if isinstance(node, dict) else last < len(node)):
                    node[last] = rng.choice(RESULT_VALUES)
            file.write_text(json.dumps(summary))
            for command in (["report", str(case / name)], ["table", str(case)]):
                code, err = _exit(command)
                tally.add((command[0], code), code, err, f"{command[0]} of {name} {i}")
    lines = [f"## Fuzzing results folders ({count} shipped results with summary.json edited, seed {seed}; "
             f"{platform.machine()}, {platform.system()}; `python benchmarks/fuzz.py --results`)", "",
             "| command | exit code | folders |", "|---|---|---|"]
    lines += [f"| {command} | {code} | {n} |" for (command, code), n in sorted(tally.codes.items())]
    tally.finish(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--robots", action="store_true", help="fuzz robot files instead of problem files")
    parser.add_argument("--results", action="store_true", help="fuzz results folders' summary.json instead")
    parser.add_argument("--count", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.robots:
        robots_(args.count or 900, args.seed)
    elif args.results:
        results_(args.count or 100, args.seed)
    else:
        main_(args.count or 1000, args.seed)
