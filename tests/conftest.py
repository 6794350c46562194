"""Shared fixtures: the paper example planned once, and helpers to write problem files.

Compiled functions go to a cache of the tests' own (GEOPLAN_TEST_CACHE, else geoplan-test-cache
in the system's temporary folder), never the user's; it is kept between runs, so a second run
finds it warm.
"""

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))  # the oracle module

os.environ["GEOPLAN_CACHE"] = os.environ.get("GEOPLAN_TEST_CACHE") or os.path.join(
    tempfile.gettempdir(), "geoplan-test-cache")
# compile before use (not in the background): a test that needs compiled code gets it
os.environ.setdefault("GEOPLAN_COMPILE", "wait")

import geoplan  # noqa: E402
from geoplan.compiled import _compiler  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER_FILE = ROOT / "problems" / "youbot_paper.yaml"


def paper_document(**changes) -> dict:
    """The paper example as a dict, with top-level keys replaced by ``changes``; without its
    ``timing`` section unless ``changes`` gives one (retiming is tested on its own)."""
    data = yaml.safe_load(PAPER_FILE.read_text())
    data.pop("timing")
    data.update(changes)
    return data


@dataclass(frozen=True)
class MatrixOnly:
    """``metric`` seen through G alone: what geoplan builds from it takes the generic form."""

    metric: object

    @property
    def name(self) -> str:
        return self.metric.name

    def inner_product_matrix(self, robot, q, active):
        return self.metric.inner_product_matrix(robot, q, active)


needs_compiler = pytest.mark.skipif(_compiler() is None, reason="no C compiler (or GEOPLAN_JIT=0): "
                                    "this test is about the compiled code")


@pytest.fixture(scope="session")
def paper_result():
    return geoplan.plan(geoplan.load_problem(PAPER_FILE))


@pytest.fixture
def write_problem(tmp_path):
    """write_problem(text_or_dict, name='p.yaml') -> path of a problem file in a temp folder."""
    def write(content, name="p.yaml"):
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path
    return write
