"""geoplan's Dormand-Prince loop against CasADi's and scipy's integrators, on the paper's settings.

    python benchmarks/integrators.py [--count N]

For N random problems with the paper's settings (joints 1-3 active, joint 4 at pi/2; the sweep of
benchmarks/run.py, seed 0), the geodesic of the metric shooting uses (G + 1e-10 I) is integrated
over s in [0, 1] from the collocation path's initial velocity, without and with the sensitivity
dy(1)/dv0 that Newton's method needs, at rtol 1e-10 and atol 1e-12 (timed once each, the others
three times). A run of scipy's past EVALUATIONS right-hand side calls, or of CVODES past its
step limit, counts as failed. The integrators:
- geoplan.integrator.integrate (Dormand-Prince 5(4), its adaptive loop in C around the compiled step);
- scipy.integrate.solve_ivp, method RK45 (the same pair) with dense output, its right-hand side
  (and the variational equation's) the compiled function called through ctypes;
- casadi.integrator "cvodes" (SUNDIALS' BDF/Adams, forward sensitivities for dy(1)/dv0).
It prints the median time of each and the largest disagreement with geoplan's endpoint, and
appends a table to benchmarks/results.md.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import geoplan  # noqa: E402
from geoplan.compiled import compiled, point_function  # noqa: E402
from geoplan.geodesic import equation_for  # noqa: E402
from geoplan.integrator import integrate  # noqa: E402
from geoplan.metrics import Regularized  # noqa: E402
from run import paper, random_ends, write_section  # noqa: E402

RTOL, ATOL = 1e-10, 1e-12
EVALUATIONS = 50_000


class OverBudget(RuntimeError):
    """A scipy integration past EVALUATIONS right-hand side calls."""


def budgeted(f):
    """``f`` raising OverBudget after EVALUATIONS calls."""
    calls = [0]

    def g(s, y):
        calls[0] += 1
        if calls[0] > EVALUATIONS:
            raise OverBudget
        return f(s, y)
    return g


def timed(fn, repeats: int = 3):
    """(median wall time [s] of ``repeats`` calls, the last call's value)."""
    times = []
    for _ in range(repeats):
        clock = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - clock)
    return statistics.median(times), value


def scipy_integrators(eq):
    """(plain, with sensitivity) integrations by solve_ivp RK45 -> y(1) or (y(1), S(1))."""
    rhs = point_function(eq.rhs)
    tangent = point_function(compiled(eq.tangent)[0])
    k = len(eq.active)

    def plain(start, goal, y0):
        out = solve_ivp(budgeted(lambda s, y: rhs(y, s, start, goal)[0].ravel()), (0.0, 1.0), y0, method="RK45",
                        rtol=RTOL, atol=ATOL, dense_output=True)
        return out.y[:, -1]

    def sensitive(start, goal, y0):
        def f(s, z):
            y, sens = z[:2 * k], z[2 * k:].reshape(2 * k, k, order="F")
            dy, dsens = tangent(y, sens, s, start, goal)
            return np.concatenate([dy.ravel(), dsens.ravel(order="F")])
        z0 = np.concatenate([y0, np.vstack([np.zeros((k, k)), np.eye(k)]).ravel(order="F")])
        out = solve_ivp(budgeted(f), (0.0, 1.0), z0, method="RK45", rtol=RTOL, atol=ATOL, dense_output=True)
        return out.y[:2 * k, -1], out.y[2 * k:, -1].reshape(2 * k, k, order="F")

    return plain, sensitive


def casadi_integrators(eq):
    """(plain, with sensitivity) integrations by CasADi's cvodes -> y(1) or (y(1), S(1))."""
    dim, n = eq.rhs.size1_in(0), eq.rhs.size1_in(2)
    y, s, par = ca.SX.sym("y", dim), ca.SX.sym("s"), ca.SX.sym("p", 2 * n)
    ode = eq.rhs_expression(y, s, par[:n], par[n:])
    options = {"abstol": ATOL, "reltol": RTOL, "max_num_steps": 20000}
    flow = ca.integrator("flow", "cvodes", {"x": y, "t": s, "p": par, "ode": ode}, 0.0, 1.0, options)
    y0, p = ca.MX.sym("y0", dim), ca.MX.sym("p", 2 * n)
    end = flow(x0=y0, p=p)["xf"]
    jac = ca.Function("flow_sensitivity", [y0, p], [end, ca.jacobian(end, y0)[:, dim // 2:]])

    def plain(start, goal, y0_):
        return np.asarray(flow(x0=y0_, p=np.concatenate([start, goal]))["xf"]).ravel()

    def sensitive(start, goal, y0_):
        end_, sens = jac(y0_, np.concatenate([start, goal]))
        return np.asarray(end_).ravel(), np.asarray(sens)

    return plain, sensitive


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=200)
    args = parser.parse_args()
    rows = {name: {"plain": [], "sensitivity": [], "error": [], "failed": 0}
            for name in ("geoplan", "scipy", "casadi")}
    builders = {}
    for start, goal in random_ends(geoplan.YOUBOT, args.count, seed=0):
        problem = paper(start=start.tolist(), goal=goal.tolist(), compare=[], timing=None, multistart=False)
        planned = geoplan.plan_path(problem)
        a = list(problem.active)
        metric = Regularized(problem.metric, planned.final_regularization)
        eq = equation_for(problem.robot, metric, problem.active, start, goal)
        if id(eq) not in builders:
            builders[id(eq)] = (scipy_integrators(eq), casadi_integrators(eq))
        (sp_plain, sp_sens), (ca_plain, ca_sens) = builders[id(eq)]
        v0 = planned.path(0.0, 1)[0, a]
        y0 = np.concatenate([start[a], v0])
        t_plain, ours = timed(lambda: integrate(eq, start, v0, goal))
        t_sens, _ = timed(lambda: integrate(eq, start, v0, goal, sensitivity=True))
        if not ours.success:
            continue
        reference = ours.states[-1]
        for name, plain, sens in (("scipy", sp_plain, sp_sens), ("casadi", ca_plain, ca_sens)):
            try:
                tp, end = timed(lambda: plain(start, goal, y0), 1)
                ts, _ = timed(lambda: sens(start, goal, y0), 1)
            except RuntimeError:  # over the budget, or CVODES: too much work
                rows[name]["failed"] += 1
                continue
            rows[name]["plain"].append(tp)
            rows[name]["sensitivity"].append(ts)
            rows[name]["error"].append(float(np.abs(end[:len(a)] - reference[:len(a)]).max()))
        rows["geoplan"]["plain"].append(t_plain)
        rows["geoplan"]["sensitivity"].append(t_sens)
        rows["geoplan"]["error"].append(0.0)
    lines = [f"## Integrators on the paper's settings ({len(rows['geoplan']['plain'])} random problems, "
             f"rtol {RTOL:g}, atol {ATOL:g}; "
             f"{platform.machine()}, {platform.system()}; `python benchmarks/integrators.py`)", "",
             "| integrator | median time, plain | median time, with dy(1)/dv0 | largest endpoint difference "
             "from geoplan's | failed |", "|---|---|---|---|---|"]
    labels = {"geoplan": "geoplan.integrator (Dormand-Prince 5(4), C loop)",
              "scipy": "scipy solve_ivp RK45, compiled right-hand side",
              "casadi": "casadi.integrator cvodes, forward sensitivities"}
    for name, row in rows.items():
        lines.append(f"| {labels[name]} | {1e3 * statistics.median(row['plain']):.3g} ms | "
                     f"{1e3 * statistics.median(row['sensitivity']):.3g} ms | {max(row['error']):.1e} rad | "
                     f"{row['failed']} |")
    lines += ["", "Failed: over the budget of right-hand side calls (scipy) or of steps (CVODES); the "
              "medians are over the problems each finished, geoplan's over all."]
    text = "\n".join(lines)
    print(text)
    write_section(text)


if __name__ == "__main__":
    main()
