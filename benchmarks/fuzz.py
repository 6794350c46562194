"""Fuzzing `geoplan run` with problem files: every exit code is 0, 2 or 3, and every exit 2 is one line.

    python benchmarks/fuzz.py [--count 1000] [--seed 0]

Each file is a shipped problem file with 1 to 3 mutations: new random start and goal inside the
youBot's limits, a key's value swapped for another type or an out-of-range number, a line of malformed
YAML (list or mapping keys, deep nesting, alias bombs, tabs, unclosed brackets, unknown tags), or
a random printable line. Each runs in this process through the CLI's `main`, with the problems
that stay valid solved (multistart off, 10 intervals, so that a run takes minutes, not hours).
Prints the count of each exit code and writes the table to benchmarks/results.md.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import platform
import random
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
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


def main_(count: int, seed: int) -> None:
    rng = random.Random(seed)
    texts = [p.read_text() for p in sorted((ROOT / "problems").glob("*.yaml"))]
    codes, not_one_line = Counter(), []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(count):
            text = mutate(rng.choice(texts), rng)
            if "multistart" not in text and "collocation" not in text:
                text += SETTINGS
            path = Path(folder) / "problems" / f"f{i:04d}.yaml"
            path.parent.mkdir(exist_ok=True)
            path.write_text(text, encoding="utf-8")
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(["run", str(path), "--out", str(Path(folder) / "out" / f"f{i:04d}")])
            codes[code] += 1
            if code == 2 and len(err.getvalue().strip().splitlines()) != 1:
                not_one_line.append(path.name)
            if code not in (0, 2, 3):
                print(f"exit {code} on file {i}:\n{text}\n{err.getvalue()}", file=sys.stderr)
    bad = sum(n for code, n in codes.items() if code not in (0, 2, 3))
    lines = [f"## Fuzzing geoplan run ({count} mutated problem files, seed {seed}; {platform.machine()}, "
             f"{platform.system()}; `python benchmarks/fuzz.py`)", "",
             "| exit code | files |", "|---|---|"]
    lines += [f"| {code} | {n} |" for code, n in sorted(codes.items())]
    lines += ["", f"Exit codes other than 0, 2 or 3: {bad}. Exits 2 with more than one line on stderr: {len(not_one_line)}."]
    print("\n".join(lines))
    write_section("\n".join(lines))
    sys.exit(1 if bad or not_one_line else 0)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main_(args.count, args.seed)
