"""The committed results/ are what the code computes now: every folder, replanned and compared.

Numbers agree to 1e-6 relative or 1e-9 absolute, except the geodesic residual (5e-2 relative: it
is the largest of a rounding-dominated residual, and moves by a per cent between CPUs). Wall
times, iteration counts and messages (which quote them) are left out, and so is which solver
solved (Newton's steps need the compiled functions: a machine without a compiler, or a process
where a test built an NLP interpreted, solves by IPOPT, to the same numbers); every other
string, the statuses among them, must be equal. A block whose status is "failed" holds its solver's last
iterate, not an answer: only its status and its keys are compared.
"""

import json
import math

import numpy as np
import pytest

import geoplan
from conftest import ROOT

FOLDERS = sorted(p.parent.name for p in (ROOT / "results").glob("*/summary.json"))
RESIDUAL_RTOL = 5e-2


def _problem_files() -> dict:
    """{name: problem file, relative to the repository as `geoplan run problems/` is run there}."""
    return {geoplan.load_problem(f).name: f.relative_to(ROOT) for f in (ROOT / "problems").glob("*.yaml")}


def _flat(tree, prefix="", failed=False):
    """{key path: value} of a summary, with the failed blocks' values replaced by their status."""
    out = {}
    items = tree.items() if isinstance(tree, dict) else enumerate(tree)
    if isinstance(tree, dict) and tree.get("status") == "failed" and prefix:
        return {f"{prefix}.status": "failed", f"{prefix}.keys": sorted(tree)}
    for key, value in items:
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, (dict, list)):
            out.update(_flat(value, path))
        elif not (str(key).endswith("time_s") or str(key) in ("iterations", "coarse_iterations", "message", "solver")):
            out[path] = value
    return out


def _agree(key: str, old, new) -> bool:
    if isinstance(old, bool) or not isinstance(old, (int, float)) or not isinstance(new, (int, float)):
        return old == new
    rtol = RESIDUAL_RTOL if key.endswith("geodesic_residual") else 1e-6
    return math.isclose(old, new, rel_tol=rtol, abs_tol=1e-9)


def test_every_problem_has_committed_results():
    """results/ has a folder for every shipped problem and none for a problem that is gone."""
    assert sorted(_problem_files()) == FOLDERS


@pytest.mark.parametrize("name", FOLDERS)
def test_committed_results_are_fresh(name, monkeypatch):
    """Replanning the problem reproduces its committed summary.json and path.csv."""
    monkeypatch.chdir(ROOT)  # robot_file is written as the problem file names it
    folder = ROOT / "results" / name
    text = (folder / "summary.json").read_text()
    committed = json.loads(text, parse_constant=lambda c: pytest.fail(f"{name}: {c} in summary.json"))
    result = geoplan.plan(geoplan.load_problem(_problem_files()[name]))
    old, new = _flat(committed), _flat(result.summary())
    assert old.keys() == new.keys(), sorted(old.keys() ^ new.keys())
    stale = [f"{key}: {old[key]!r} -> {new[key]!r}" for key in old if not _agree(key, old[key], new[key])]
    assert not stale, stale
    path = np.genfromtxt(folder / "path.csv", delimiter=",", skip_header=1)
    s, q, xyz = result.samples()
    assert np.abs(path - np.column_stack([s, q, xyz])).max() <= 1e-9
