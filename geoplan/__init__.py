"""geoplan: shortest-path motion planning for robot arms as geodesics.

    >>> import geoplan
    >>> problem = geoplan.load_problem("problems/youbot_paper.yaml")
    >>> result = geoplan.plan(problem)
    >>> result.summary()["path_length_m"]

The verbs load lazily, so ``import geoplan`` (and ``geoplan --help``) stay fast.
"""

from importlib import import_module

from .errors import GeoplanError, ProblemError

__version__ = "0.1.0"

_LAZY = {
    "load_problem": "problem",
    "problem_from_dict": "problem",
    "Problem": "problem",
    "plan": "pipeline",
    "plan_path": "planner",
    "compare_methods": "compare",
    "time_path": "timing",
    "shoot": "shooting",
    "solve_shooting": "shooting",
    "retime": "timing",
    "Limits": "problem",
    "Result": "result",
    "PathPlan": "result",
    "Comparison": "result",
    "Timing": "result",
    "TimingSettings": "problem",
    "write_results": "outputs",
    "YOUBOT": "robot",
    "Robot": "robot",
    "load_robot": "robot_file",
    "load_urdf": "urdf",
}

__all__ = ["GeoplanError", "ProblemError", "__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'geoplan' has no attribute {name!r}")
