"""CasADi functions compiled to machine code, cached on disk by the hash of what they compute.

CasADi's virtual machine spends about 10 ns per instruction; the same function generated as C
and compiled runs 10-15 times faster. The compiler (``cc``) runs once per distinct function on a
machine, then the shared library is loaded from the cache (``$GEOPLAN_CACHE``, else
``$XDG_CACHE_HOME/geoplan``, else ``~/.cache/geoplan``). Numbers are unchanged: the generated
code performs the same IEEE operations in the same order.

Calling a CasADi function from Python costs 70-120 us of argument conversion, and turning a
result of many columns into numpy about 40 ns per number: more than the compiled work itself.
:func:`point_function` and :func:`batch_function` call the compiled code directly through ctypes,
numpy arrays in and out, one point or many (a C loop over the points).

Without a C compiler, with an unwritable cache, or with ``GEOPLAN_JIT=0``, the functions stay
interpreted and those calls go through CasADi: slower, never different. A library not yet in the
cache is built by a detached background process, and the run that asked for it stays
interpreted, so no run waits for the compiler (the paper example's first run: about 2 s instead
of 7; the full-pose metric's waited 26 s for it); ``GEOPLAN_COMPILE=wait`` compiles it first, as
the tests do. The builder builds a large source (the full-pose metric's) twice: at -O0 first,
in seconds, code 3 times faster than the interpreter's; then at LARGE_FLAGS, which takes cc 20 s
for code 3 times faster again. :func:`upgraded` swaps a function for each library once it is
built, so that a long computation (an integration) gains from it while it runs; the calls of
:func:`point_function` and :func:`batch_function`, and :func:`compiled_source`, swap themselves.

:func:`compiled_by` goes one step further for geoplan's builders: a key of what they build from
(robot, metric, joints) and a digest of geoplan's source index the library, so a process loads
it without building the functions' expressions at all.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import fields, is_dataclass
from functools import cache
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

# -ffp-contract=off: no fused multiply-adds, so the compiled code rounds as CasADi's interpreter
# does, on every CPU (gcc contracts by default where the target has FMA, such as aarch64).
FLAGS = ("-O2", "-ffp-contract=off", "-shared", "-fPIC")
# Generated sources this long (the full-pose and kinetic-energy metrics' interval functions and
# sensitivity steps) are compiled at -O1: -O2 took twice as long to compile them and ran the
# same instructions. Smaller sources, such as the paper example's, run faster at -O2.
LARGE_SOURCE, LARGE_FLAGS = 1_000_000, ("-O1", "-ffp-contract=off", "-shared", "-fPIC")
# The background builder's first build of a large source: -O0, as its optimised build takes cc
# 20 s (see the module docstring); the same IEEE operations, so the same numbers.
QUICK_FLAGS = ("-O0", "-ffp-contract=off", "-shared", "-fPIC")
_LIBRARY_OF: dict[int, tuple[ca.Function, Path]] = {}  # id of a compiled function -> its library
# id of a function interpreted, or built at QUICK_FLAGS, while its library is being built ->
# (the function, its position, the names of its library's functions, the library)
_PENDING: dict[int, tuple[ca.Function, int, list[str], Path]] = {}
_SUCCESSOR: dict[int, tuple[ca.Function, ca.Function]] = {}  # id of one -> (it, what upgraded() gave)
LOOK_EVERY = 0.5  # [s] how often a pending function's point or batch call looks for its library
_SOURCES: dict[tuple, ctypes.CDLL] = {}  # compiled_source's libraries, loaded, by (cache, name, source)
_NEXT_LOOK: dict[tuple, float] = {}      # those being built -> when to look again

# Appended to every library: evaluate one function at `count` points, input i of point k at
# in_base[i] + k * in_stride[i] (stride 0: shared by all points), outputs likewise.
_BATCH_LOOP = """
CASADI_SYMBOL_EXPORT int geoplan_batch_{name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, const casadi_real** in_base, casadi_real** out_base,
    const casadi_int* in_stride, const casadi_int* out_stride, casadi_int count) {{
  casadi_int k, i;
  for (k = 0; k < count; ++k) {{
    for (i = 0; i < {n_in}; ++i) arg[i] = in_base[i] + k * in_stride[i];
    for (i = 0; i < {n_out}; ++i) res[i] = out_base[i] + k * out_stride[i];
    if ({name}(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    return _cache_dir(*(os.environ.get(name) for name in ("GEOPLAN_CACHE", "XDG_CACHE_HOME", "HOME")))


@cache  # made once per value of the variables it reads: it is asked for at every use of a library
def _cache_dir(geoplan_cache: str | None, xdg_cache_home: str | None, home: str | None) -> Path:
    if geoplan_cache:
        return Path(geoplan_cache)
    return Path(xdg_cache_home or Path.home() / ".cache") / "geoplan"


def compiled(*functions: ca.Function, differentiable: tuple[str, ...] = (),
             extra_source: str = "") -> tuple[ca.Function, ...]:
    """``functions`` compiled together into one shared library (or unchanged, see the module),
    their outputs stored dense, with hand-written C ``extra_source`` that may call them (reach
    it through :func:`native_call`).

    Compiled functions have no derivatives, except those named in ``differentiable``, which get
    their first-order reverse mode (what an NLP solver's setup asks of its objective)."""
    functions = tuple(_dense_outputs(f) for f in functions)
    if _compiler() is None:
        return functions
    # The key: what determines the C source. Serialising the functions is cheaper than
    # generating their source, and a background build makes the source from them.
    settings = [",".join(differentiable), extra_source, _BATCH_LOOP, repr((FLAGS, LARGE_FLAGS, LARGE_SOURCE))]
    try:
        serialized = [f.serialize() for f in functions]
        what = "\0".join(serialized + settings)
        job = {"functions": serialized, "differentiable": list(differentiable), "extra_source": extra_source}
        make = lambda: _source(functions, differentiable, extra_source)  # noqa: E731
    except RuntimeError:  # a function CasADi cannot serialise: key it by its source, made once
        what = _source(functions, differentiable, extra_source)
        job, make = {"source": what}, lambda: what
    names, library = [f.name() for f in functions], _library(functions[0].name(), what)
    built = _built(library, make, job)
    externals = _loaded(names, built) if built else None
    if built != library and not _waits():  # upgraded() later
        for i, function in enumerate(functions if externals is None else externals):
            _PENDING[id(function)] = (function, i, names, library)
    return functions if externals is None else externals


def upgraded(function: ca.Function) -> ca.Function:
    """``function`` itself, or where :func:`compiled` gave it interpreted (or built at
    QUICK_FLAGS) while its library was being built, the library's function once it is there
    (the same each time): the same numbers, faster. A stat of the cache per call while it is
    pending."""
    while id(function) in _SUCCESSOR:
        function = _SUCCESSOR[id(function)][1]
    entry = _PENDING.get(id(function))
    if entry is None:
        return function
    _, i, names, library = entry
    candidates = [library] if id(function) in _LIBRARY_OF else [library, _quick(library)]
    for candidate in candidates:
        if candidate.exists() and (externals := _loaded(names, candidate)) is not None:
            del _PENDING[id(function)]
            _SUCCESSOR[id(function)] = (function, externals[i])
            if candidate != library:
                _PENDING[id(externals[i])] = (externals[i], i, names, library)
            return externals[i]
    return function


def _loaded(names: list[str], library: Path) -> tuple[ca.Function, ...] | None:
    """The functions ``names`` of ``library``, registered for :func:`native_call`, or None where
    the library cannot give them."""
    try:
        externals = tuple(ca.external(name, str(library)) for name in names)
    except RuntimeError:
        return None
    for external in externals:
        _LIBRARY_OF[id(external)] = (external, library)
    return externals


def compiled_by(key: tuple | None, build, differentiable: tuple[str, ...] = (),
                extra_source: str = "") -> tuple[ca.Function, ...]:
    """``compiled(*build(), ...)`` for a builder whose functions ``key`` determines, together
    with geoplan's own source (:func:`_code_version`): where this machine has compiled them
    before, their library is loaded and ``build`` is never called: no symbolic construction,
    and no serialising of it for :func:`compiled`'s key (most of a process's first plan)."""
    if key is None:  # nothing keys these functions: built every time
        return compiled(*build(), differentiable=differentiable, extra_source=extra_source)
    # The index: the functions' names and their library's file name (in the same cache folder,
    # wherever that is mounted).
    index = cache_dir() / f"{_key(repr(key) + _code_version())}.index"
    if _compiler() is not None:
        try:
            names, name = index.read_text().split("\n")
            library = index.with_name(name)
        except (OSError, ValueError):  # not indexed yet, or an index that names no file
            library = None
        # the file itself: a library still loaded in this process would load after it is gone
        externals = _loaded(names.split(","), library) if library and library.exists() else None
        if externals is not None:
            return externals
    functions = compiled(*build(), differentiable=differentiable, extra_source=extra_source)
    if id(functions[0]) in _LIBRARY_OF and id(functions[0]) not in _PENDING:  # its final library
        try:
            tmp = index.with_name(f".{index.name}.{os.getpid()}")
            tmp.write_text(",".join(f.name() for f in functions) + "\n" + _LIBRARY_OF[id(functions[0])][1].name)
            os.replace(tmp, index)
        except OSError:
            pass
    return functions


def key_of(*parts) -> tuple | None:
    """A :func:`compiled_by` key of what a builder builds from: robots by their fingerprint,
    geoplan's own records (metrics) by their fields, plain values as they are; None (key
    nothing) where a part is of a class from outside geoplan, whose code geoplan's source
    digest does not cover (a user's metric, say)."""
    try:
        return tuple(_plain(part) for part in parts)
    except TypeError:
        return None


def _plain(value):
    """``value`` as plain, reproducible values for :func:`key_of` (TypeError: it has none)."""
    value = getattr(value, "fingerprint", value)  # a Robot
    if value is None or isinstance(value, (bool, int, float, str, bytes)):
        return value
    if isinstance(value, tuple):
        return tuple(_plain(item) for item in value)
    if is_dataclass(value) and type(value).__module__.startswith("geoplan."):
        return (type(value).__qualname__, *(_plain(getattr(value, f.name)) for f in fields(value)))
    raise TypeError(f"{type(value).__name__} has no key")


@cache
def _code_version() -> str:
    """A digest of the versions that decide what geoplan's builders build: geoplan's source
    files, CasADi's and numpy's, and the compiler's flags."""
    digest = hashlib.sha256(repr((ca.__version__, np.__version__, FLAGS, LARGE_FLAGS, LARGE_SOURCE)).encode())
    package = Path(__file__).parent
    for source in sorted(package.rglob("*.py")):
        digest.update(str(source.relative_to(package)).encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()


def _source(functions, differentiable, extra_source: str) -> str:
    """The C source of a library of ``functions``: CasADi's code, the batch loops, the extra C."""
    generator = ca.CodeGenerator("geoplan_jit.c", {"with_header": False})
    for function in functions:
        generator.add(function)
        if function.name() in differentiable:
            generator.add(function.reverse(1))  # found by ca.external as adj1_<name>
    loops = [_BATCH_LOOP.format(name=f.name(), n_in=f.n_in(), n_out=f.n_out()) for f in functions]
    return generator.dump() + "".join(loops) + extra_source


def compiled_source(name: str, source: str) -> ctypes.CDLL | None:
    """A hand-written C ``source`` compiled and loaded (cached like the rest), or None without
    a compiler, with an unwritable cache, with GEOPLAN_JIT=0 or while it is built in the
    background. Ask at each use: while it is built, the cache is looked at again at most every
    LOOK_EVERY seconds, and once loaded the library is kept."""
    where = (cache_dir(), name, source)  # not the library's path, which hashes the whole source
    if where in _SOURCES:
        return _SOURCES[where]
    if time.monotonic() < _NEXT_LOOK.get(where, 0.0):
        return None
    library = _built(_library(name, source), lambda: source, {"source": source})
    try:
        loaded = ctypes.CDLL(str(library)) if library else None
    except OSError:
        loaded = None
    if loaded is not None:
        _SOURCES[where] = loaded
    else:
        _NEXT_LOOK[where] = time.monotonic() + LOOK_EVERY
    return loaded


def _compiler() -> str | None:
    """The C compiler to use, or None (none installed, or GEOPLAN_JIT=0)."""
    if os.environ.get("GEOPLAN_JIT", "1") == "0":
        return None
    return shutil.which("cc") or shutil.which("gcc")


def _library(name: str, what: str) -> Path:
    """Where the library named ``name`` (its first function's) and keyed by ``what`` (text that
    determines its source) is cached."""
    return cache_dir() / f"{name}_{_key(what)}.so"


def _quick(library: Path) -> Path:
    """Where ``library``'s build at QUICK_FLAGS is cached, while its own is being built."""
    return library.with_suffix(".quick.so")


def _built(library: Path, source, job: dict) -> Path | None:
    """``library``, the C ``source()`` compiled, or while the background builder builds it its
    quick build (QUICK_FLAGS) if that is there; None when it cannot be, or is not yet. A missing
    library is compiled here and now with GEOPLAN_COMPILE=wait; by default it is built by a
    background process from ``job`` (the serialised functions, or the source) for the next run,
    and this one stays interpreted."""
    compiler = _compiler()
    if compiler is None:
        return None
    if library.exists():
        return library
    try:
        if not _waits():
            _build_later(compiler, library, job)
            return _quick(library) if _quick(library).exists() else None
        with _compiling(library):  # another process compiling it: wait for its library
            if not library.exists():
                _compile(compiler, source(), library)
    except (OSError, subprocess.SubprocessError):
        return None
    return library


def _waits() -> bool:
    """Whether a missing library is compiled at once (GEOPLAN_COMPILE=wait), not in the background."""
    return os.environ.get("GEOPLAN_COMPILE", "background") == "wait"


def _build_later(compiler: str, library: Path, job: dict) -> None:
    """Queue ``library``'s ``job`` in the cache (a .job file, once) and start the builder unless
    one runs: a single detached process that builds the queued jobs one at a time, so that it
    takes one core from the run that queued them, not one per library."""
    import json
    import sys

    library.parent.mkdir(parents=True, exist_ok=True)
    marker = library.with_suffix(".job")
    if not marker.exists():
        tmp = marker.with_name(f".{marker.name}.{os.getpid()}")
        tmp.write_text(json.dumps(dict(job, compiler=compiler, library=str(library))))
        os.replace(tmp, marker)
    if _builder_running(library.parent):
        return
    subprocess.Popen([sys.executable, "-m", "geoplan.compiled", str(library.parent)],
                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True, env=dict(os.environ, GEOPLAN_COMPILE="wait"))


def _builder_running(cache: Path) -> bool:
    """Whether a builder holds the cache's builder lock (where fcntl exists; else: assume not)."""
    with _locked(cache / "builder.lock", wait=False) as held:
        return not held


def _build_queue(cache: Path) -> None:
    """The builder: holding the builder lock, build every queued job until none is left (jobs
    queued meanwhile included); another builder already at it: leave. Jobs are built in the
    order they were queued, the order a run needs them in; a large source is built at
    QUICK_FLAGS first, and optimised after every other job's first build."""
    with _locked(cache / "builder.lock", wait=False) as held:
        if not held:
            return
        jobs: dict[Path, SimpleNamespace] = {}  # queued job -> what it asks, and its source once made
        while (marker := _next_job(cache, jobs)) is not None:
            job = jobs[marker]
            try:
                library = Path(job.asked["library"])
                if not library.exists():
                    job.source = job.source or _job_source(job.asked)
                    quick = not job.started and len(job.source) >= LARGE_SOURCE and not _quick(library).exists()
                    job.started = True
                    target = _quick(library) if quick else library
                    with _compiling(target):
                        if not library.exists() and not target.exists():
                            _compile(job.asked["compiler"], job.source, target, QUICK_FLAGS if quick else None)
                    if quick:
                        continue  # queued still, for its optimised build
                _quick(library).unlink(missing_ok=True)  # superseded (processes that loaded it keep it)
            except (OSError, ValueError, KeyError, RuntimeError, subprocess.SubprocessError):
                pass  # a broken job: dropped (its library stays interpreted)
            del jobs[marker]
            marker.unlink(missing_ok=True)


def _next_job(cache: Path, jobs: dict) -> Path | None:
    """The queued job to build next (read into ``jobs``): the first queued that is not started,
    else the first queued; None when the queue is empty."""
    import json

    queued = []
    for marker in cache.glob("*.job"):
        try:
            queued.append((marker.stat().st_mtime_ns, marker.name, marker))
        except OSError:  # gone since the glob
            continue
    queued = [marker for *_, marker in sorted(queued)]
    for marker in queued:
        if marker not in jobs:
            try:
                jobs[marker] = SimpleNamespace(asked=json.loads(marker.read_text()), source="", started=False)
            except (OSError, ValueError):  # unreadable: dropped
                marker.unlink(missing_ok=True)
    queued = [marker for marker in queued if marker in jobs]
    return next((m for m in queued if not jobs[m].started), queued[0] if queued else None)


def _job_source(asked: dict) -> str:
    """The C source a queued job asks for: given, or generated from its serialised functions."""
    if "source" in asked:
        return asked["source"]
    functions = [ca.Function.deserialize(text) for text in asked["functions"]]
    return _source(functions, tuple(asked["differentiable"]), asked["extra_source"])


def _compiling(library: Path):
    """An exclusive lock on compiling ``library`` among processes (where fcntl exists)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    return _locked(library.with_suffix(".lock"), wait=True)


@contextmanager
def _locked(path: Path, wait: bool):
    """Hold an exclusive lock on ``path`` among processes, waiting for it or (``wait`` false)
    not; yields whether it is held. Without fcntl (not on this platform) it is always held:
    processes may then compile the same library twice."""
    try:
        import fcntl
    except ImportError:
        yield True
        return
    with open(path, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def native_call(function: ca.Function) -> "_NativeCall | None":
    """The direct call of a function from :func:`compiled` (its ``extra(name)`` functions and
    per-thread ``work()`` buffers serve the extra C), or None when it is interpreted."""
    if id(function) in _LIBRARY_OF:
        return _NativeCall(function, _LIBRARY_OF[id(function)][1])
    return None


def point_function(function: ca.Function):
    """``call(*inputs) -> list of outputs`` at one point, numpy arrays in and out (outputs shaped
    as the function's). Thread-safe: each thread gets work arrays of its own. The call of a
    function still waiting for its library goes native once the library is there (see
    :class:`_Upgrading`)."""
    return _upgrading(function, _point_call)


def batch_function(function: ca.Function):
    """``call(*inputs) -> list of outputs`` at m points: input i is an (m, nnz_i) array, one row
    per point (a matrix input flattened column-major), or a (nnz_i,) array that every point
    shares; each output comes as (m, nnz) likewise. Thread-safe, and upgrading, like
    :func:`point_function`."""
    return _upgrading(function, _batch_call)


def _point_call(function: ca.Function):
    native = native_call(function)
    return native if native is not None else lambda *inputs: _casadi_point(function, inputs)


def _batch_call(function: ca.Function):
    native = native_call(function)
    return native.batch if native is not None else lambda *inputs: _casadi_batch(function, inputs)


def _upgrading(function: ca.Function, make):
    """``make(function)``, the call of ``function`` as compiled as it is now; for a function
    waiting for its library (see :func:`upgraded`), an :class:`_Upgrading` call."""
    function = upgraded(function)
    return _Upgrading(function, make) if id(function) in _PENDING else make(function)


class _Upgrading:
    """The call of a function interpreted (or built at QUICK_FLAGS) while its library is built,
    which looks for the library at most every LOOK_EVERY seconds and, once it is there, calls
    the library's function. Kinematics, dynamics and the like keep their calls for the
    process's life: a sweep's worker that began on a machine's first run would otherwise stay
    interpreted to its end."""

    def __init__(self, function: ca.Function, make):
        self.function, self._make = function, make  # function: the one called now
        self._call, self._next_look = make(function), time.monotonic() + LOOK_EVERY

    def __call__(self, *inputs):
        if self._next_look is not None and time.monotonic() >= self._next_look:
            newer = upgraded(self.function)
            if newer is not self.function:
                self.function, self._call = newer, self._make(newer)
            # a quick build waits for the optimised one: keep looking
            self._next_look = time.monotonic() + LOOK_EVERY if id(newer) in _PENDING else None
        return self._call(*inputs)


class _NativeCall:
    """One compiled function called through ctypes, with work buffers of its own for each thread
    (ctypes lets go of the GIL during the call)."""

    def __init__(self, function: ca.Function, library: Path):
        self.library = ctypes.CDLL(str(library))  # kept: its code must stay loaded
        name = function.name()
        sizes = [ctypes.c_longlong() for _ in range(4)]  # casadi_int of the generated code
        getattr(self.library, name + "_work")(*(ctypes.byref(size) for size in sizes))
        self._sizes = tuple(max(size.value, 1) for size in sizes)   # arg, res, iw, w
        self._nnz_in = [function.nnz_in(i) for i in range(function.n_in())]
        self._nnz_out = [function.nnz_out(i) for i in range(function.n_out())]
        self._shapes = [function.size_out(i) for i in range(function.n_out())]
        self._call = getattr(self.library, name)
        self._call.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._call.restype = ctypes.c_int
        self._batch = getattr(self.library, "geoplan_batch_" + name)
        self._batch.argtypes = [ctypes.c_void_p] * 8 + [ctypes.c_longlong]
        self._batch.restype = ctypes.c_int
        self._local = threading.local()
        self._extras: dict[str, object] = {}

    def extra(self, name: str):
        """The function ``name`` of the hand-written C compiled with this one (``extra_source``),
        returning int, as ctypes calls it."""
        if name not in self._extras:
            function = getattr(self.library, name)
            function.restype = ctypes.c_int
            self._extras[name] = function
        return self._extras[name]

    def work(self) -> SimpleNamespace:
        """This thread's buffers: ``arg``, ``res`` (pointer arrays), ``iw``, ``w``, and the
        input and output arrays they point to."""
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            n_arg, n_res, n_iw, n_w = self._sizes
            inputs = [np.zeros(nnz) for nnz in self._nnz_in]
            outputs = [np.zeros(nnz) for nnz in self._nnz_out]
            iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
            arg = (ctypes.c_void_p * n_arg)(*[a.ctypes.data for a in inputs])
            res = (ctypes.c_void_p * n_res)(*[r.ctypes.data for r in outputs])
            buffers = self._local.buffers = SimpleNamespace(
                inputs=inputs, outputs=outputs, iw=iw, w=w, arg=arg, res=res,
                pointers=(arg, res, iw.ctypes.data, w.ctypes.data, 0))
        return buffers

    def __call__(self, *inputs) -> list[np.ndarray]:
        buffers = self.work()
        for buffer, value in zip(buffers.inputs, inputs):
            buffer[:] = value.ravel(order="F") if np.ndim(value) > 1 else value
        if self._call(*buffers.pointers):
            raise RuntimeError("compiled function failed")
        return [out.reshape(shape, order="F").copy() for out, shape in zip(buffers.outputs, self._shapes)]

    def batch(self, *inputs) -> list[np.ndarray]:
        buffers = self.work()
        arrays = [np.ascontiguousarray(value, dtype=float) for value in inputs]
        count = _points(arrays, self._nnz_in)
        outputs = [np.empty((count, nnz)) for nnz in self._nnz_out]
        in_base = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        out_base = (ctypes.c_void_p * len(outputs))(*[o.ctypes.data for o in outputs])
        in_stride = np.array([nnz if a.ndim == 2 else 0 for a, nnz in zip(arrays, self._nnz_in)],
                             dtype=np.int64)
        out_stride = np.array(self._nnz_out, dtype=np.int64)
        if self._batch(buffers.arg, buffers.res, buffers.iw.ctypes.data, buffers.w.ctypes.data,
                       in_base, out_base, in_stride.ctypes.data, out_stride.ctypes.data, count):
            raise RuntimeError("compiled function failed")
        return outputs


def _points(arrays: list[np.ndarray], nnz_in: list[int]) -> int:
    """The number of points of a batch call, after checking every input's shape."""
    count = max((len(a) for a in arrays if a.ndim == 2), default=1)
    for a, nnz in zip(arrays, nnz_in):
        if a.shape not in ((count, nnz), (nnz,)):
            raise ValueError(f"input of shape {a.shape}: expected ({count}, {nnz}) or ({nnz},)")
    return count


def _casadi_point(function: ca.Function, inputs) -> list[np.ndarray]:
    """:func:`point_function`'s contract through CasADi's own (interpreted) call."""
    return [np.asarray(out) for out in function.call(list(inputs))]


def _casadi_batch(function: ca.Function, inputs) -> list[np.ndarray]:
    """:func:`batch_function`'s contract through CasADi's own (interpreted) call."""
    arrays = [np.asarray(value, dtype=float) for value in inputs]
    count = _points(arrays, [function.nnz_in(i) for i in range(function.n_in())])
    args = []
    for i, a in enumerate(arrays):
        rows, cols = function.size_in(i)
        if a.ndim == 2:  # (m, rows * cols) -> rows x (cols * m), the points side by side
            a = a.reshape(count, cols, rows).transpose(2, 0, 1).reshape(rows, count * cols)
        else:
            a = a.reshape(rows, cols, order="F")
        args.append(a)
    outputs = []
    for i, out in enumerate(function.call(args)):
        rows, cols = function.size_out(i)
        out = np.asarray(out).reshape(rows, count, cols)
        outputs.append(out.transpose(1, 2, 0).reshape(count, rows * cols))
    return outputs


def _dense_outputs(function: ca.Function) -> ca.Function:
    """``function`` with its outputs stored dense (structural zeros included), as callers of
    compiled code expect them."""
    if all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
        return function
    inputs = function.sx_in() if function.is_a("SXFunction") else function.mx_in()
    outputs = [ca.densify(out) for out in function.call(inputs)]
    return ca.Function(function.name(), inputs, outputs, function.name_in(), function.name_out())


def _flags(source: str) -> tuple[str, ...]:
    """The compiler's flags for ``source``: LARGE_FLAGS from LARGE_SOURCE characters on."""
    return LARGE_FLAGS if len(source) >= LARGE_SOURCE else FLAGS


def _key(what: str) -> str:
    """The cache key of a library: what determines its source, CasADi's version and the machine."""
    parts = (what, ca.__version__, platform.machine(), platform.system())
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def _compile(compiler: str, source: str, library: Path, flags: tuple[str, ...] | None = None) -> None:
    """Compile ``source`` into ``library`` with ``flags`` (default: :func:`_flags`), atomically
    (parallel processes may race to it)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as work:
        c_file, so_file = Path(work) / "source.c", Path(work) / library.name
        c_file.write_text(source)
        subprocess.run([compiler, *(flags or _flags(source)), "-o", str(so_file), str(c_file)], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
        os.replace(so_file, library)


if __name__ == "__main__":  # python -m geoplan.compiled CACHE: the background builder
    import sys

    _build_queue(Path(sys.argv[1]))
