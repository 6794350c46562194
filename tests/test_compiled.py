"""Compiled functions: the same numbers as CasADi's own evaluation, one point or many."""

import json

import casadi as ca
import numpy as np
import pytest

from conftest import needs_compiler
from geoplan import compiled as jit


def _function(name):
    """A function with a vector and a matrix input, a sparse and a matrix output."""
    x, m = ca.SX.sym("x", 3), ca.SX.sym("m", 2, 3)
    return ca.Function(name, [x, m], [ca.vertcat(ca.sin(x[0]) * x[1], 0, x[2] ** 2), ca.mtimes(m, x) * m[0, 1]])


def _by_numpy(x, m):
    """The probe function of _function, written out in numpy (the same IEEE operations)."""
    return [np.array([[np.sin(x[0]) * x[1]], [0.0], [x[2] ** 2]]), (m @ x)[:, None] * m[0, 1]]


@pytest.mark.parametrize("jit_on", [pytest.param(True, marks=needs_compiler), False])
def test_point_and_batch_calls_equal_numpy(monkeypatch, jit_on):
    """Compiled (or, with GEOPLAN_JIT=0, interpreted) point and batch calls give the function's
    values as numpy computes them (to 1 ulp: sin may round differently), a shared input
    broadcast to every point and matrices flattened column-major."""
    monkeypatch.setenv("GEOPLAN_JIT", "1" if jit_on else "0")
    reference = _function(f"probe_{int(jit_on)}")
    (function,) = jit.compiled(reference)
    assert (id(function) in jit._LIBRARY_OF) == jit_on
    rng = np.random.default_rng(0)
    xs, m = rng.normal(size=(7, 3)), rng.normal(size=(2, 3))
    batch = jit.batch_function(function)(xs, m.ravel(order="F"))
    point = jit.point_function(function)
    for k, x in enumerate(xs):
        expected = _by_numpy(x, m)
        got = point(x, m)
        for e, g, b in zip(expected, got, batch):
            assert g.shape == e.shape and np.allclose(g, e, rtol=2.3e-16, atol=0)
            assert np.array_equal(b[k], g.ravel(order="F"))


@pytest.mark.parametrize("jit_on", [pytest.param(True, marks=needs_compiler), False])
def test_batch_rejects_wrong_shapes(monkeypatch, jit_on):
    """An input neither (m, nnz) nor (nnz,) is refused with the shapes named."""
    monkeypatch.setenv("GEOPLAN_JIT", "1" if jit_on else "0")
    (function,) = jit.compiled(_function(f"probe_shapes_{int(jit_on)}"))
    with pytest.raises(ValueError, match=r"expected"):
        jit.batch_function(function)(np.zeros((4, 2)), np.zeros(6))


def test_native_calls_from_threads_do_not_mix():
    """Four threads calling one compiled function (ctypes lets go of the GIL) each get their own
    answers, 2000 calls apiece."""
    from concurrent.futures import ThreadPoolExecutor

    reference = _function("probe_threads")
    (function,) = jit.compiled(reference)
    point, batch = jit.point_function(function), jit.batch_function(function)
    m = np.arange(6.0).reshape(2, 3, order="F")

    def worker(seed):
        x = np.random.default_rng(seed).normal(size=3)
        expected = [np.asarray(out) for out in reference(x, m)]
        for _ in range(2000):
            got = point(x, m)
            rows = batch(np.tile(x, (3, 1)), m.ravel(order="F"))
            if not all(np.array_equal(g, e) and np.array_equal(r[1], e.ravel(order="F"))
                       for g, r, e in zip(got, rows, expected)):
                return False
        return True

    with ThreadPoolExecutor(4) as pool:
        assert all(pool.map(worker, range(4)))


@needs_compiler
def test_a_large_function_compiled_at_its_flags_gives_the_same_numbers(monkeypatch):
    """A generated source of LARGE_SOURCE characters or more (here lowered to 10 000) is compiled
    with LARGE_FLAGS (-O1) and still agrees with CasADi's own evaluation to 0 ulp."""
    monkeypatch.setattr(jit, "LARGE_SOURCE", 10_000)
    x = ca.SX.sym("x", 6)
    y = x
    for i in range(40):  # a chain of distinct operations, as in the NLP's Hessians
        y = ca.sin(y * (1 + i / 1000)) + ca.vertcat(y[1:], y[0]) * ca.cos(y[i % 6])
    reference = ca.Function("probe_large", [x], [y])
    source = ca.CodeGenerator("probe.c", {"with_header": False})
    source.add(reference)
    assert jit._flags(source.dump()) == jit.LARGE_FLAGS != jit.FLAGS
    (function,) = jit.compiled(reference)
    assert id(function) in jit._LIBRARY_OF
    for point in np.random.default_rng(1).normal(size=(20, 6)):
        assert np.array_equal(jit.point_function(function)(point)[0], np.asarray(reference(point)))


@needs_compiler
def test_the_cache_is_keyed_by_the_function_not_its_generated_source(monkeypatch, tmp_path):
    """A function compiled before is loaded without generating C again (the key is its
    serialisation), and a function that computes anything else gets a library of its own."""
    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))
    jit.compiled(_function("probe_key"))
    assert len(list(tmp_path.glob("probe_key_*.so"))) == 1

    def no_codegen(*args, **kwargs):
        raise AssertionError("C was generated for a function already in the cache")

    with monkeypatch.context() as patch:
        patch.setattr(ca, "CodeGenerator", no_codegen)
        (again,) = jit.compiled(_function("probe_key"))  # rebuilt from scratch: the same function
    assert id(again) in jit._LIBRARY_OF
    x, m = ca.SX.sym("x", 3), ca.SX.sym("m", 2, 3)
    other = ca.Function("probe_key", [x, m], [ca.vertcat(ca.sin(x[0]) * x[1], 0, x[2] ** 3), m * 2])
    (changed,) = jit.compiled(other)
    assert len(list(tmp_path.glob("probe_key_*.so"))) == 2
    point, ones = np.array([0.3, -1.2, 2.0]), np.ones((2, 3))
    assert np.array_equal(jit.point_function(changed)(point, ones)[0], np.asarray(other(point, ones)[0]))


@needs_compiler
def test_functions_compiled_by_a_key_load_again_without_being_built(monkeypatch, tmp_path):
    """compiled_by builds and compiles a key's functions once; after that the key loads their
    library without calling the builder (the same numbers), another key builds its own, a copy
    of the cache folder elsewhere loads its own copy, and a key whose library was deleted
    builds again rather than fail."""
    import shutil

    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))
    built = []

    def build(name):
        def builder():
            built.append(name)
            return (_function(name),)
        return builder

    (first,) = jit.compiled_by(("probe", 1), build("probe_by_key"))
    (again,) = jit.compiled_by(("probe", 1), build("never built"))
    assert built == ["probe_by_key"] and id(again) in jit._LIBRARY_OF
    point, ones = np.array([0.3, -1.2, 2.0]), np.arange(6.0).reshape(2, 3)
    for out, expected in zip(jit.point_function(again)(point, ones), _by_numpy(point, ones)):
        assert np.array_equal(out, expected)
    jit.compiled_by(("probe", 2), build("probe_by_key"))
    assert built == ["probe_by_key"] * 2
    moved = tmp_path.parent / f"{tmp_path.name}_moved"  # the cache folder mounted elsewhere
    shutil.copytree(tmp_path, moved)
    monkeypatch.setenv("GEOPLAN_CACHE", str(moved))
    for library in tmp_path.glob("probe_by_key_*.so"):
        library.unlink()
    (loaded,) = jit.compiled_by(("probe", 1), build("never built"))
    assert built == ["probe_by_key"] * 2 and jit._LIBRARY_OF[id(loaded)][1].parent == moved
    for library in moved.glob("probe_by_key_*.so"):
        library.unlink()
    (rebuilt,) = jit.compiled_by(("probe", 1), build("probe_by_key"))
    assert built == ["probe_by_key"] * 3 and id(rebuilt) in jit._LIBRARY_OF


@needs_compiler
def test_a_process_plans_the_paper_example_from_the_keyed_libraries_alone(paper_result):
    """Once a process has planned the paper example (the fixture), a new one plans it again
    with no function compiled() or serialised (all come keyed from the cache: no symbolic
    construction of them), and gets the same path."""
    import subprocess
    import sys

    from conftest import PAPER_FILE

    script = f"""
import casadi, numpy as np, geoplan, geoplan.compiled as jit
def refuse(*args, **kwargs):
    raise AssertionError("built, not loaded by its key")
jit.compiled = refuse
casadi.Function.serialize = refuse
result = geoplan.plan(geoplan.load_problem({str(PAPER_FILE)!r}))
print(repr(result.planned.path_length_m))
"""
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True).stdout
    assert float(out) == paper_result.planned.path_length_m


def test_keys_name_geoplans_own_values_and_refuse_a_users_classes():
    """key_of: a robot by its fingerprint, geoplan's metrics by their fields (so equal values give
    equal keys, different ones different keys); None for a metric class defined outside
    geoplan, whose code the source digest does not cover."""
    from dataclasses import dataclass

    from geoplan import YOUBOT
    from geoplan.metrics import ArcLength, Pose, Regularized

    @dataclass(frozen=True)
    class Mine:
        name: str = "mine"

    key = jit.key_of("f", YOUBOT, Regularized(Pose(0.1), 1e-8), (0, 1, 2), 3, False)
    assert key == jit.key_of("f", YOUBOT, Regularized(Pose(0.1), 1e-8), (0, 1, 2), 3, False)
    assert key != jit.key_of("f", YOUBOT, Regularized(Pose(0.2), 1e-8), (0, 1, 2), 3, False)
    assert key[1] == YOUBOT.fingerprint and jit.key_of(ArcLength()) == (("ArcLength", "arc_length"),)
    assert jit.key_of("f", YOUBOT, Regularized(Mine(), 1e-8)) is None
    assert jit.key_of(Mine()) is None


@needs_compiler
def test_a_function_that_cannot_be_serialised_is_keyed_by_its_source(monkeypatch, tmp_path):
    """Where CasADi cannot serialise a function, its generated C is the key: it is still
    compiled, cached once, and gives CasADi's numbers; its C is generated once a call (the key
    is the source that is compiled)."""
    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))

    def refuse(self):
        raise RuntimeError("not serialisable")

    generated, generator = [], ca.CodeGenerator

    def counting(*args, **kwargs):
        generated.append(True)
        return generator(*args, **kwargs)

    monkeypatch.setattr(ca.Function, "serialize", refuse)
    monkeypatch.setattr(ca, "CodeGenerator", counting)
    reference = _function("probe_unserialisable")
    for _ in range(2):
        (function,) = jit.compiled(reference)
    assert len(generated) == 2
    assert id(function) in jit._LIBRARY_OF
    assert len(list(tmp_path.glob("probe_unserialisable_*.so"))) == 1
    x, m = np.array([0.3, -1.2, 2.0]), np.arange(6.0).reshape(2, 3)
    got, expected = jit.point_function(function)(x, m), reference(x, m)
    assert all(np.array_equal(g, np.asarray(e)) for g, e in zip(got, expected))


@needs_compiler
def test_the_paper_example_interpreted_gives_the_compiled_answers(paper_result, tmp_path):
    """`geoplan run` of the paper example with GEOPLAN_JIT=0 (CasADi's interpreter, TOPP-RA's
    passes in numpy) writes the summary of the compiled run: every number to 1e-9 relative
    (times and iteration counts aside; the solutions differ by 1e-11 rad, so the deviations
    between paths are compared to that and the geodesic residual to 5e-2), every string equal but
    the messages that quote times and who solved the NLP: the compiled run by Newton's steps
    (whose band solver is compiled C), the interpreted one by IPOPT."""
    import json
    import os
    import subprocess
    import sys

    from conftest import PAPER_FILE

    env = dict(os.environ, GEOPLAN_JIT="0")
    subprocess.run([sys.executable, "-m", "geoplan.cli", "run", str(PAPER_FILE), "--out", str(tmp_path)],
                   check=True, capture_output=True, env=env)
    interpreted = json.loads((tmp_path / "summary.json").read_text())
    compiled = paper_result.summary()

    def flat(tree, prefix=""):
        items = tree.items() if isinstance(tree, dict) else enumerate(tree)
        out = {}
        for key, value in items:
            path = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(value, (dict, list)):
                out.update(flat(value, path))
            elif not str(key).endswith("time_s") and key not in ("iterations", "solver", "message"):
                out[path] = value
        return out

    assert (compiled["solver"], interpreted["solver"]) == ("newton", "ipopt")
    assert compiled["message"].replace("projected Newton", "IPOPT") == interpreted["message"]
    a, b = flat(compiled), flat(interpreted)
    assert a.keys() == b.keys()
    for key in a:
        if key.endswith("geodesic_residual"):  # rounding-dominated (see test_fresh_results)
            assert b[key] == pytest.approx(a[key], rel=5e-2), key
        elif key.endswith("deviation_rad"):  # between two paths that agree to 1e-11 rad
            assert b[key] == pytest.approx(a[key], abs=1e-11), key
        elif isinstance(a[key], float):
            assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-15), key
        else:
            assert a[key] == b[key], key


@needs_compiler
def test_a_missing_library_is_built_in_the_background(monkeypatch, tmp_path):
    """By default (GEOPLAN_COMPILE unset) a library missing from the cache is queued and built by
    one detached builder while the caller goes on interpreted: the first call returns CasADi's
    own function at once, the library appears (within 60 s), the next call loads it, and both
    give the numbers of numpy's evaluation; the queue is empty afterwards."""
    import time

    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("GEOPLAN_COMPILE")
    functions = [_function(f"probe_background_{i}") for i in range(3)]
    first = [jit.compiled(f)[0] for f in functions]
    assert all(id(f) not in jit._LIBRARY_OF for f in first)  # interpreted, not waited for
    assert len(list(tmp_path.glob("*.job"))) >= 1
    deadline = time.time() + 60
    while len(list(tmp_path.glob("probe_background_*.so"))) < 3 and time.time() < deadline:
        time.sleep(0.1)
    while list(tmp_path.glob("*.job")) and time.time() < deadline:
        time.sleep(0.1)
    assert len(list(tmp_path.glob("probe_background_*.so"))) == 3 and not list(tmp_path.glob("*.job"))
    point, ones = np.array([0.3, -1.2, 2.0]), np.ones((2, 3))
    for function, interpreted in zip(functions, first):
        (loaded,) = jit.compiled(function)
        assert id(loaded) in jit._LIBRARY_OF
        for out, expected in zip(jit.point_function(loaded)(point, ones), _by_numpy(point, ones)):
            assert np.array_equal(out, expected)
        assert np.array_equal(np.asarray(interpreted(point, ones)[1]), _by_numpy(point, ones)[1])


def _large_function(name):
    """A function whose generated source is long (a chain of distinct operations, as in the
    NLP's Hessians): 'large' once LARGE_SOURCE is lowered to 10 000 characters."""
    x = ca.SX.sym("x", 6)
    y = x
    for i in range(40):
        y = ca.sin(y * (1 + i / 1000)) + ca.vertcat(y[1:], y[0]) * ca.cos(y[i % 6])
    return ca.Function(name, [x], [y])


@pytest.fixture
def queue_only(monkeypatch, tmp_path):
    """Background compiling into tmp_path, with no builder process started: the test builds the
    queue itself (jit._build_queue), when it wants to."""
    monkeypatch.setenv("GEOPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("GEOPLAN_COMPILE")
    monkeypatch.setattr(jit, "LARGE_SOURCE", 10_000)
    monkeypatch.setattr(jit, "_builder_running", lambda cache: True)  # so none is started
    return tmp_path


def _build_quick(library):
    """Build ``library``'s queued job at QUICK_FLAGS, as the builder's first build of it does."""
    job = json.loads(library.with_suffix(".job").read_text())
    jit._compile(job["compiler"], jit._job_source(job), jit._quick(library), jit.QUICK_FLAGS)


@needs_compiler
def test_a_large_library_is_built_quick_first_and_upgraded_to_its_optimised_build(queue_only):
    """A large source, queued, is built at QUICK_FLAGS first: compiled() then loads that quick
    library (and compiled_by does not index it), upgraded() swaps it for the optimised library
    once built (and gives that for the interpreted function too); interpreted, quick and
    optimised give the same numbers, to the bit."""
    cache = queue_only
    (interpreted,) = jit.compiled(_large_function("probe_quick"))
    assert id(interpreted) not in jit._LIBRARY_OF and jit.upgraded(interpreted) is interpreted
    library = jit._PENDING[id(interpreted)][3]
    marker = library.with_suffix(".job")
    _build_quick(library)
    quick = jit.upgraded(interpreted)
    assert jit._LIBRARY_OF[id(quick)][1] == jit._quick(library) and jit.upgraded(quick) is quick
    (keyed,) = jit.compiled_by(("probe_quick",), lambda: (_large_function("probe_quick"),))
    assert jit._LIBRARY_OF[id(keyed)][1] == jit._quick(library) and not list(cache.glob("*.index"))
    jit._build_queue(cache)  # the quick build is there: the optimised one, and the queue is empty
    assert library.exists() and not marker.exists() and not jit._quick(library).exists()
    final = jit.upgraded(quick)
    assert jit._LIBRARY_OF[id(final)][1] == library and jit.upgraded(final) is final
    assert jit.upgraded(interpreted) is final  # each upgrade is remembered
    (indexed,) = jit.compiled_by(("probe_quick",), lambda: (_large_function("probe_quick"),))
    assert jit._LIBRARY_OF[id(indexed)][1] == library and len(list(cache.glob("*.index"))) == 1
    for point in np.random.default_rng(2).normal(size=(10, 6)):
        expected = np.asarray(interpreted(point))
        for function in (quick, final, indexed):
            assert np.array_equal(jit.point_function(function)(point)[0], expected)


@needs_compiler
def test_the_builder_builds_in_queue_order_every_first_build_before_an_optimised_one(queue_only, monkeypatch):
    """Queued: a large source, then a small one. The builder builds the large one's quick
    library, then the small one, then the large one optimised, each at its flags."""
    import os

    cache, built = queue_only, []
    real_compile = jit._compile

    def recording(compiler, source, library, flags=None):
        built.append((library.name.split("_")[1], flags or jit._flags(source)))
        real_compile(compiler, source, library, flags)

    monkeypatch.setattr(jit, "_compile", recording)
    jit.compiled(_large_function("probe_large_order"))
    jit.compiled(_function("probe_small_order"))
    large, small = [*cache.glob("probe_large_order_*.job"), *cache.glob("probe_small_order_*.job")]
    os.utime(large, ns=(10**18, 10**18))  # queued first, whatever the file system's clock says
    os.utime(small, ns=(2 * 10**18, 2 * 10**18))
    jit._build_queue(cache)
    assert [name for name, _ in built] == ["large", "small", "large"], built
    assert [flags for _, flags in built] == [jit.QUICK_FLAGS, jit.FLAGS, jit.LARGE_FLAGS]
    assert not list(cache.glob("*.job")) and len(list(cache.glob("probe_*_order_*.so"))) == 2  # quick removed


@needs_compiler
def test_an_nlp_built_interpreted_is_built_again_once_its_functions_are_compiled(queue_only, monkeypatch):
    """A sweep's worker builds its NLP while the background compiler builds the NLP's functions:
    build_nlp gives it interpreted until then, then the NLP built from the quick build, then
    from the optimised one (a worker keeps its NLP for all its problems). IPOPT's solves are
    the same from each, iteration for iteration and to the bit (the box interior point, which
    the compiled ones would solve with first, switched off); so are the two compiled ones' solves
    by the box interior point."""
    from geoplan import collocation
    from geoplan.metrics import ArcLength, Regularized
    from geoplan.path import joint_linear
    from geoplan.robot import YOUBOT
    from oracle import PAPER_GOAL, PAPER_START

    cache = queue_only
    structure = (YOUBOT, Regularized(ArcLength(), 0.25), (0, 1, 2), 8, 3)  # functions of its own
    nlps = [collocation.build_nlp(*structure)]
    assert collocation.build_nlp(*structure) is nlps[0] and not nlps[0].superseded()
    library = jit._PENDING[id(nlps[0]._functions[0])][3]
    _build_quick(library)
    nlps.append(collocation.build_nlp(*structure))
    jit._build_queue(cache)
    nlps.append(collocation.build_nlp(*structure))
    assert len({id(nlp) for nlp in nlps}) == 3 and collocation.build_nlp(*structure) is nlps[2]
    assert [jit._LIBRARY_OF.get(id(nlp._functions[0]), (None, None))[1] for nlp in nlps] == [
        None, jit._quick(library), library]
    guess = nlps[0].resample(joint_linear(PAPER_START, PAPER_GOAL))
    interior = [nlp.solve(PAPER_START, PAPER_GOAL, guess, 1e-10) for nlp in nlps[1:]]
    assert [solution.solver for solution in interior] == ["interior_point"] * 2
    assert interior[0].iterations == interior[1].iterations
    assert np.array_equal(interior[0].path.control, interior[1].path.control)
    monkeypatch.setattr(collocation.nlp.CollocationNLP, "_interior_point", lambda *args: None)
    solutions = [nlp.solve(PAPER_START, PAPER_GOAL, guess, 1e-10) for nlp in nlps]
    for solution in solutions:
        assert solution.success and solution.solver == "ipopt" and solution.iterations == solutions[0].iterations
        assert np.array_equal(solution.path.control, solutions[0].path.control)


@pytest.fixture
def interpreted_calls(monkeypatch):
    """(kind, function name) of every point or batch call that goes through CasADi's interpreter."""
    calls = []
    for kind in ("point", "batch"):
        real = getattr(jit, f"_casadi_{kind}")
        monkeypatch.setattr(jit, f"_casadi_{kind}", lambda f, inputs, real=real, kind=kind: (
            calls.append((kind, f.name())), real(f, inputs))[1])
    return calls


@needs_compiler
def test_point_and_batch_calls_of_a_queued_function_go_native_once_it_is_built(queue_only, monkeypatch,
                                                                             interpreted_calls):
    """Calls made while a function's library is queued are interpreted; once the library is
    built they call it (no interpreted call more), with the numbers of numpy's evaluation, to
    the bit. They look for it at most every LOOK_EVERY seconds: with an hour, a call keeps
    interpreting after the build."""
    monkeypatch.setattr(jit, "LOOK_EVERY", 0.0)
    (function,), (slow,) = jit.compiled(_function("probe_upgrading")), jit.compiled(_function("probe_slowly"))
    calls = [jit.point_function(function), jit.batch_function(function)]
    monkeypatch.setattr(jit, "LOOK_EVERY", 3600.0)
    calls.append(jit.point_function(slow))  # its first look: in an hour
    monkeypatch.setattr(jit, "LOOK_EVERY", 0.0)
    x, m = np.array([0.3, -1.2, 2.0]), np.ones((2, 3))

    def check():
        expected = _by_numpy(x, m)
        for got, want in zip(calls[0](x, m), expected):
            assert np.array_equal(got, want)
        for got, want in zip(calls[1](x[None, :], m.ravel(order="F")), expected):
            assert np.array_equal(got[0], want.ravel(order="F"))
        for got, want in zip(calls[2](x, m), expected):
            assert np.array_equal(got, want)

    check()
    assert [kind for kind, _ in interpreted_calls] == ["point", "batch", "point"]
    jit._build_queue(queue_only)
    check()
    assert [kind for kind, _ in interpreted_calls] == ["point", "batch", "point", "point"]
    assert id(calls[0].function) in jit._LIBRARY_OF and id(calls[1].function) in jit._LIBRARY_OF


@needs_compiler
def test_a_queued_large_function_calls_its_quick_build_then_its_optimised_one(queue_only, monkeypatch):
    """A batch call made while a large source is queued calls its QUICK_FLAGS build once that is
    there, and its optimised library once that is: the same numbers from each, to the bit."""
    monkeypatch.setattr(jit, "LOOK_EVERY", 0.0)
    (interpreted,) = jit.compiled(_large_function("probe_upgrading_large"))
    library = jit._PENDING[id(interpreted)][3]
    call = jit.batch_function(interpreted)
    points = np.random.default_rng(4).normal(size=(5, 6))
    expected = call(points)[0]
    _build_quick(library)
    assert np.array_equal(call(points)[0], expected)
    assert jit._LIBRARY_OF[id(call.function)][1] == jit._quick(library)
    jit._build_queue(queue_only)
    assert np.array_equal(call(points)[0], expected)
    assert jit._LIBRARY_OF[id(call.function)][1] == library


@needs_compiler
def test_a_hand_written_source_is_loaded_once_built(queue_only, monkeypatch):
    """compiled_source gives None while its source is queued and, asked again after the build,
    the library, whose function works."""
    import ctypes

    monkeypatch.setattr(jit, "LOOK_EVERY", 0.0)
    source = "int geoplan_probe_twice(int x) { return 2 * x; }\n"
    assert jit.compiled_source("geoplan_probe_twice", source) is None
    jit._build_queue(queue_only)
    library = jit.compiled_source("geoplan_probe_twice", source)
    library.geoplan_probe_twice.restype = ctypes.c_int
    assert library.geoplan_probe_twice(21) == 42


@needs_compiler
def test_a_process_that_began_on_an_empty_cache_goes_native_once_it_is_built(queue_only, monkeypatch,
                                                                           interpreted_calls):
    """The calls a process keeps for its life (a robot's kinematics, the line IK's Newton step
    and its continuation loop in C, TOPP-RA's passes) start interpreted on an empty cache and
    call the libraries once the builder has built them: no more interpreted calls, and the same
    line IK to the bit."""
    import dataclasses

    from geoplan import guesses, reachability
    from geoplan.kinematics import kinematics
    from geoplan.robot import YOUBOT
    from oracle import PAPER_GOAL, PAPER_START

    monkeypatch.setattr(jit, "LOOK_EVERY", 0.0)
    robot = dataclasses.replace(YOUBOT, name="probe_empty_cache")  # functions of its own
    kin = kinematics(robot)
    s = np.linspace(0.0, 1.0, 51)
    target = kin.position_many(PAPER_GOAL[None, :])[0]
    assert guesses._newton_step(robot, (0, 1, 2))[2] is None  # the continuation loop: in Python
    assert reachability._library() is None  # the passes: in numpy
    before = guesses.line_ik(kin, PAPER_START, target, (0, 1, 2), s, PAPER_GOAL)
    assert {"position", "ik_newton_step"} <= {name for _, name in interpreted_calls}
    jit._build_queue(queue_only)
    interpreted_calls.clear()
    assert guesses._newton_step(robot, (0, 1, 2))[2] is not None and reachability._library() is not None
    after = guesses.line_ik(kin, PAPER_START, target, (0, 1, 2), s, PAPER_GOAL)
    assert interpreted_calls == [] and np.array_equal(after, before)
