"""The flow of the geodesic equation: Dormand-Prince 5(4) with adaptive steps and dense output.

The method of MATLAB's ODE45, with its 4th-order dense output. On request the variational
equation dS/ds = (df/dy) S is integrated alongside with the same steps, so S(1) is the exact
derivative of the computed flow with respect to the initial velocity: the Jacobian Newton's method
needs for the boundary-value problem (see :mod:`geoplan.shooting`). The step is a compiled CasADi
function and the adaptive loop runs in C around it (a Python loop without a compiler).

Written here rather than taken from a library because it is measured to be worth it: on 30
random problems with the paper's settings (benchmarks/integrators.py, results.md) a geodesic
with its sensitivity took a median 4 ms here, 144 ms by scipy's solve_ivp (RK45, the compiled
right-hand side) and 801 ms by CasADi's CVODES with forward sensitivities, each of which also
gave up on half the problems that this integrator solved.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from functools import cache, cached_property

import casadi as ca
import numpy as np

from .compiled import compiled_by, native_call, point_function, upgraded

# Dormand & Prince (1980) RK5(4)7M; dense output coefficients of Shampine (1986), as in scipy.
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
_A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
      [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
      [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
      [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])


# The adaptive loop of integrate(), in C, around the compiled step: the same steps, without the
# 20 us of Python each. Codes: 0 reached s = 1, 1 out of steps, 2 not finite, 3 step underflow.
# ``first`` and ``first_S`` hold the first stage, the last one of the step accepted before; at
# s = 0 it is the last stage of a step of length 0, and the first step is _initial_step's.
_LOOP_ARGS = {
    False: "arg[0] = y; arg[1] = first; arg[2] = &sv; arg[3] = &hh; arg[4] = start; arg[5] = goal; "
           "res[0] = y_new; res[1] = err; res[2] = stage;",
    True: "arg[0] = y; arg[1] = S; arg[2] = first; arg[3] = first_S; arg[4] = &sv; arg[5] = &hh; "
          "arg[6] = start; arg[7] = goal; res[0] = y_new; res[1] = S_new; res[2] = err; "
          "res[3] = stage; res[4] = last_S;",
}
_ADAPTIVE_LOOP = """
#include <math.h>
CASADI_SYMBOL_EXPORT int geoplan_integrate_{name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, double* y, double* S, double* first, double* first_S,
    const double* start, const double* goal, double rtol, double atol,
    long long max_steps, double* knots, double* states, double* stages, long long* taken,
    double* s_end) {{
  double y_new[{dim}], S_new[{ns} + 1], last_S[{ns} + 1], err[{dim}], stage[{dim} * 7];
  double s = 0.0, sv = 0.0, hh = 0.0, h, d0 = 0.0, d1 = 0.0;
  long long n = 0;
  int i, code = 0;
  for (i = 0; i < {dim}; ++i) first[i] = 0.0;
  for (i = 0; i < {ns}; ++i) first_S[i] = 0.0;
  {args}
  if ({name}(arg, res, iw, w, 0)) {{ *taken = 0; *s_end = 0.0; return 2; }}
  for (i = 0; i < {dim}; ++i) {{
    const double scale = atol + rtol * fabs(y[i]);
    first[i] = stage[6 * {dim} + i];
    d0 += (y[i] / scale) * (y[i] / scale);
    d1 += (first[i] / scale) * (first[i] / scale);
  }}
  for (i = 0; i < {ns}; ++i) first_S[i] = last_S[i];
  d0 = sqrt(d0 / {dim}); d1 = sqrt(d1 / {dim});
  h = fmin(d0 > 1e-5 && d1 > 1e-5 ? 0.01 * d0 / d1 : 1e-6, 0.1);
  while (s < 1.0) {{
    double norm = 0.0;
    int finite = 1;
    if (n >= max_steps) {{ code = 1; break; }}
    if (h > 1.0 - s) h = 1.0 - s;
    sv = s; hh = h;
    {args}
    if ({name}(arg, res, iw, w, 0)) {{ code = 2; break; }}
    for (i = 0; i < {dim}; ++i) {{
      const double e = err[i] / (atol + rtol * fmax(fabs(y[i]), fabs(y_new[i])));
      norm += e * e;
      if (!isfinite(y_new[i])) finite = 0;
    }}
    norm = sqrt(norm / {dim});
    if (!isfinite(norm) || !finite) {{
      h *= 0.1;
      if (h < 1e-14) {{ code = 2; break; }}
      continue;
    }}
    if (norm <= 1.0) {{
      s += h; ++n;
      for (i = 0; i < {dim}; ++i) {{ y[i] = y_new[i]; states[n * {dim} + i] = y[i]; }}
      for (i = 0; i < {ns}; ++i) {{ S[i] = S_new[i]; first_S[i] = last_S[i]; }}
      for (i = 0; i < {dim} * 7; ++i) stages[(n - 1) * {dim} * 7 + i] = stage[i];
      for (i = 0; i < {dim}; ++i) first[i] = stage[6 * {dim} + i];
      knots[n] = s;
      h *= norm > 0 ? fmin(5.0, fmax(0.2, 0.9 * pow(norm, -0.2))) : 5.0;
    }} else {{
      h *= fmax(0.2, 0.9 * pow(norm, -0.2));
      if (h < 1e-14) {{ code = 3; break; }}
    }}
  }}
  *taken = n; *s_end = s;
  return code;
}}
"""




_STEP_NAME = {False: "dopri_step", True: "dopri_sensitivity_step"}  # by sensitivity
UPGRADE_EVERY = 16  # steps of the Python loop between looks for the step's library


class Steps:
    """The compiled Dormand-Prince steps of one GeodesicEquation (see :func:`steps_of`). A step
    still interpreted (or built fast, not optimised) while the compiler builds its library is
    swapped for the library's once it is there (geoplan.compiled.upgraded), at the next access."""

    def __init__(self, eq):
        self.eq = eq
        self._functions: dict[bool, ca.Function] = {}
        self._calls: dict[bool, tuple] = {}  # sensitivity -> (native call or None, point call)

    @property
    def native_steps(self) -> dict:
        """{sensitivity: the compiled step's native call, or None}: the adaptive loop in C."""
        return {flag: self.native(flag) for flag in (False, True)}

    def native(self, sensitivity: bool):
        """The step's (``sensitivity``: the sensitivity step's) native call, or None."""
        return self._calls_of(sensitivity)[0]

    @property
    def step_call(self):
        """(y, first, s, h, start, goal) -> (y_new, error, stages (2k, 7)): one Dormand-Prince
        step, ``first`` y' at (y, s), the last stage of the step before (first same as last); a
        fast numpy call (geoplan.compiled.point_function)."""
        return self._calls_of(False)[1]

    @property
    def sensitivity_step_call(self):
        """(y, S, first, first_S, s, h, start, goal) -> (y_new, S_new, error, stages, last_S):
        the step and dy/dv0's, ``first_S`` (dy'/dy) S at (y, s), ``last_S`` that at the end; a
        fast numpy call."""
        return self._calls_of(True)[1]

    def _calls_of(self, sensitivity: bool) -> tuple:
        """(native call or None, point call) of the step, built on first use, upgraded to its
        library when that has been built."""
        function = self._functions.get(sensitivity)
        newer = self._compiled(sensitivity) if function is None else upgraded(function)
        if newer is not function:
            self._functions[sensitivity] = newer
            # two calls with buffers of their own: the adaptive loop repoints the first's arg and res
            self._calls[sensitivity] = (native_call(newer), point_function(newer))
        return self._calls[sensitivity]

    def _compiled(self, sensitivity: bool) -> ca.Function:
        def build():
            return (_dormand_prince_step(self.eq.rhs_expression, self.eq.tangent if sensitivity else None),)

        k = len(self.eq.active)
        loop = _ADAPTIVE_LOOP.format(name=_STEP_NAME[sensitivity], dim=2 * k, ns=2 * k * k if sensitivity else 0,
                                     args=_LOOP_ARGS[sensitivity])
        return compiled_by(self.eq.key("dormand_prince", sensitivity), build, extra_source=loop)[0]


@cache
def steps_of(eq) -> Steps:
    """The steps of ``eq``, built and compiled when first used."""
    return Steps(eq)


def _dormand_prince_step(rhs: ca.Function, tangent: ca.Function | None) -> ca.Function:
    """One Dormand-Prince step, and with a ``tangent`` (GeodesicEquation.tangent) that of dy/dv0
    (the variational equation dS/ds = (df/dy) S). The first stage is an input: it is the last
    stage of the step before, at the same point (first same as last: 6 evaluations a step, not
    7). An MX function calling ``rhs`` or ``tangent`` 6 times, so its generated code holds them
    once rather than inlined 6 times (seconds less of cc)."""
    dim = rhs.size1_in(0)
    k = dim // 2
    n = rhs.size1_in(2)
    y, sens = ca.MX.sym("y", dim), ca.MX.sym("S", dim, k)
    first, first_sens = ca.MX.sym("first", dim), ca.MX.sym("first_S", dim, k)
    s, h, start, goal = ca.MX.sym("s"), ca.MX.sym("h"), ca.MX.sym("start", n), ca.MX.sym("goal", n)
    stages, sens_stages = [first], [first_sens]
    for i in range(1, 7):
        yi = y + h * sum(_A[i][j] * stages[j] for j in range(i))
        if tangent is None:
            stages.append(rhs(yi, s + _C[i] * h, start, goal))
        else:
            si = sens + h * sum(_A[i][j] * sens_stages[j] for j in range(i))
            stage, sens_stage = tangent(yi, si, s + _C[i] * h, start, goal)
            stages.append(stage)
            sens_stages.append(sens_stage)
    y_new = y + h * sum(_B[i] * stages[i] for i in range(7))
    error = h * sum(_E[i] * stages[i] for i in range(7))
    if tangent is None:
        return ca.Function(_STEP_NAME[False], [y, first, s, h, start, goal], [y_new, error, ca.horzcat(*stages)])
    s_new = sens + h * sum(_B[i] * sens_stages[i] for i in range(7))
    return ca.Function(_STEP_NAME[True], [y, sens, first, first_sens, s, h, start, goal],
                       [y_new, s_new, error, ca.horzcat(*stages), sens_stages[6]])


@dataclass(frozen=True)
class Flow:
    """The integrated geodesic: a callable path with dense output, and how the integration went."""

    active: tuple[int, ...]
    start: np.ndarray           # (n,) [rad]; inactive joints move linearly to goal
    goal: np.ndarray
    knots: np.ndarray = field(repr=False)       # (m + 1,) step boundaries in s
    states: np.ndarray = field(repr=False)      # (m + 1, 2k) y at the knots
    stages: np.ndarray = field(repr=False)      # (m, 2k, 7) Runge-Kutta stages of each step
    sensitivity: np.ndarray | None = field(repr=False)  # (2k, k) dy(1)/dv(0), if it was integrated
    success: bool
    message: str

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """Full-configuration q, q' or q'' at s, (len(s), n): dense output (4th order)."""
        return self.derivatives(s, (order,))[0]

    def derivatives(self, s, orders=(0, 1, 2)) -> list[np.ndarray]:
        """[self(s, order) for order in orders]; q and q' from one evaluation of the state."""
        if not set(orders) <= {0, 1, 2}:
            raise ValueError("order must be 0, 1 or 2")
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), self.knots[0], self.knots[-1])
        a, k = list(self.active), len(self.active)
        step = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)
        h = self._widths[step][:, None]
        x = ((s - self.knots[step]) / h[:, 0])[:, None]
        c1, c2, c3, c4 = self._polynomials.take(step, axis=1)  # y = y0 + h (c1 x + ... + c4 x^4)
        delta = self.goal - self.start
        inactive = [j for j in range(len(self.start)) if j not in a]
        if 0 in orders or 1 in orders:
            y = self.states.take(step, axis=0) + h * ((((c4 * x + c3) * x + c2) * x + c1) * x)
        outs = []
        for order in orders:
            out = np.empty((len(s), len(self.start)))
            if order == 0:
                out[:, a] = y[:, :k]
                out[:, inactive] = self.start[inactive] + s[:, None] * delta[inactive]
            elif order == 1:
                out[:, a] = y[:, k:]
                out[:, inactive] = delta[inactive]
            else:  # d(q')/ds = dy'/dx / h
                out[:, a] = (((4 * c4[:, k:] * x + 3 * c3[:, k:]) * x + 2 * c2[:, k:]) * x + c1[:, k:])
                out[:, inactive] = 0.0
            outs.append(out)
        return outs

    @cached_property
    def _widths(self) -> np.ndarray:
        return np.diff(self.knots)

    @cached_property
    def _polynomials(self) -> np.ndarray:
        """(4, m, 2k): each step's dense output as c1 x + c2 x^2 + c3 x^3 + c4 x^4 (x its share
        of the step), the stages weighted by Shampine's coefficients once."""
        return np.ascontiguousarray((self.stages @ _P).transpose(2, 0, 1))


def integrate(eq, start: np.ndarray, velocity: np.ndarray,
              goal: np.ndarray | None = None, rtol: float = 1e-10, atol: float = 1e-12,
              max_steps: int = 20000, sensitivity: bool = False) -> Flow:
    """Integrate the geodesic of ``eq`` (a geodesic.GeodesicEquation) from q(0) = start with
    q_a'(0) = velocity over s in [0, 1].

    start, goal: full configurations [rad] (goal only moves the inactive joints; default start);
    velocity: (k,) initial q_a' [rad per unit s]; ``sensitivity``: also integrate dy/dv0 (about
    3 times the work). Never raises for numerical trouble: a Flow with success False and the
    reason, holding what was integrated so far.
    """
    a = list(eq.active)
    start = np.asarray(start, dtype=float)
    goal = start if goal is None else np.asarray(goal, dtype=float)
    k = len(a)
    y = np.concatenate([start[a], np.asarray(velocity, dtype=float)])
    sens = np.vstack([np.zeros((k, k)), np.eye(k)])
    native = steps_of(eq).native(sensitivity)
    if native is not None:  # the first stage and step too are the C loop's
        return _integrate_natively(eq, native, start, goal, y, sens, rtol, atol, max_steps, sensitivity)
    first, first_s = _first_stages(eq, y, sens, start, goal, sensitivity)
    h = _initial_step(y, first, rtol, atol)
    return _integrate_in_python(eq, start, goal, y, sens, first, first_s, h, rtol, atol, max_steps, sensitivity)


def _first_stages(eq, y, sens, start, goal, sensitivity: bool) -> tuple:
    """(y', (dy'/dy) S or None) at s = 0, by the equation's CasADi functions."""
    if sensitivity:
        first, first_s = (np.asarray(out) for out in eq.tangent(y, sens, 0.0, start, goal))
        return first.ravel(), first_s
    return np.asarray(eq.rhs(y, 0.0, start, goal)).ravel(), None


def _integrate_in_python(eq, start, goal, y, sens, first, first_s, h, rtol, atol, max_steps,
                         sensitivity) -> Flow:
    """:func:`integrate`'s adaptive loop in Python, around the step (no native loop): an
    interpreted step, which every UPGRADE_EVERY steps is swapped for its library if the
    background compiler has built it meanwhile (the same numbers, 3 to 8 times faster)."""
    steps, k = steps_of(eq), len(eq.active)
    s, knots, states, stages = 0.0, [0.0], [y], []
    success, message = True, "reached s = 1"
    tries = 0
    while s < 1.0:
        if len(stages) >= max_steps:
            success, message = False, f"more than {max_steps} steps before s = 1 (stopped at s = {s:.6g})"
            break
        if tries % UPGRADE_EVERY == 0:
            call = steps.sensitivity_step_call if sensitivity else steps.step_call
        tries += 1
        h = min(h, 1.0 - s)
        if sensitivity:
            y_new, s_new, error, kk, last_s = call(y, sens, first, first_s, s, h, start, goal)
        else:
            (y_new, error, kk), s_new, last_s = call(y, first, s, h, start, goal), None, None
        y_new = y_new.ravel()
        scaled = error.ravel() / (atol + rtol * np.maximum(np.abs(y), np.abs(y_new)))
        norm = math.sqrt(scaled @ scaled / len(scaled))
        if not math.isfinite(norm) or not math.isfinite(y_new.sum()):
            h *= 0.1
            if h < 1e-14:
                success, message = False, (f"the geodesic equation is singular near s = {s:.6g} "
                                           "(G is not invertible there)")
                break
            continue
        if norm <= 1.0:
            s += h
            y, sens, first, first_s = y_new, s_new, kk[:, 6], last_s
            knots.append(s)
            states.append(y)
            stages.append(kk)
            h *= min(5.0, max(0.2, 0.9 * norm ** -0.2)) if norm > 0 else 5.0
        else:
            h *= max(0.2, 0.9 * norm ** -0.2)
            if h < 1e-14:
                success, message = False, f"step size underflow near s = {s:.6g} (singular metric?)"
                break
    return _flow(eq, start, goal, np.array(knots), np.array(states), np.array(stages).reshape(-1, 2 * k, 7),
                 sens if sensitivity else None, success, message)


def _integrate_natively(eq, native, start, goal, y, sens, rtol, atol, max_steps, sensitivity) -> Flow:
    """:func:`integrate`'s loop run in C (the _ADAPTIVE_LOOP of the compiled step)."""
    dim = len(y)
    knots, states = np.empty(max_steps + 1), np.empty((max_steps + 1, dim))
    stages = np.empty((max_steps, 7, dim))  # each step's (dim, 7) stages, column-major
    knots[0], states[0] = 0.0, y
    y, sens, first = y.copy(), np.asfortranarray(sens), np.empty(dim)
    first_s = np.empty(sens.size if sensitivity else 1)
    taken, s_end = ctypes.c_longlong(), ctypes.c_double()
    work = native.work()
    loop = native.extra("geoplan_integrate_" + _STEP_NAME[sensitivity])
    code = loop(work.arg, work.res, ctypes.c_void_p(work.iw.ctypes.data), ctypes.c_void_p(work.w.ctypes.data),
                ctypes.c_void_p(y.ctypes.data), ctypes.c_void_p(sens.ctypes.data),
                ctypes.c_void_p(first.ctypes.data), ctypes.c_void_p(first_s.ctypes.data),
                ctypes.c_void_p(start.ctypes.data), ctypes.c_void_p(goal.ctypes.data),
                ctypes.c_double(rtol), ctypes.c_double(atol),
                ctypes.c_longlong(max_steps), ctypes.c_void_p(knots.ctypes.data),
                ctypes.c_void_p(states.ctypes.data), ctypes.c_void_p(stages.ctypes.data),
                ctypes.byref(taken), ctypes.byref(s_end))
    n, s = taken.value, s_end.value
    message = {0: "reached s = 1",
               1: f"more than {max_steps} steps before s = 1 (stopped at s = {s:.6g})",
               2: f"the geodesic equation is singular near s = {s:.6g} (G is not invertible there)",
               3: f"step size underflow near s = {s:.6g} (singular metric?)"}[code]
    return _flow(eq, start, goal, knots[:n + 1], states[:n + 1], stages[:n].transpose(0, 2, 1),
                 sens if sensitivity else None, code == 0, message)


def _flow(eq, start, goal, knots, states, stages, sensitivity, success, message) -> Flow:
    """The Flow of an integration, kept callable even when the first step failed."""
    if len(knots) < 2:
        knots, states = np.append(knots, 1.0), np.vstack([states, states[:1]])
        stages = np.zeros((1, states.shape[1], 7))
    return Flow(tuple(eq.active), start, goal, knots, states, stages, sensitivity, success, message)


def _initial_step(y: np.ndarray, f: np.ndarray, rtol: float, atol: float) -> float:
    """A first step of the size whose error would be about the tolerance (Hairer, II.4)."""
    scale = atol + rtol * np.abs(y)
    d0, d1 = np.sqrt(np.mean((y / scale) ** 2)), np.sqrt(np.mean((f / scale) ** 2))
    h = 0.01 * d0 / d1 if d0 > 1e-5 and d1 > 1e-5 else 1e-6
    return float(min(h, 0.1))
