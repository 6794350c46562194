"""CasADi functions compiled to machine code, cached on disk by the hash of their C source.

CasADi's virtual machine spends about 10 ns per instruction; the same function generated as C
and compiled runs 10-15 times faster. The compiler (``cc``) runs once per distinct function on a
machine, then the shared library is loaded from the cache (``$GEOPLAN_CACHE``, else
``$XDG_CACHE_HOME/geoplan``, else ``~/.cache/geoplan``). Numbers are unchanged: the generated
code performs the same IEEE operations in the same order.

Without a C compiler, with an unwritable cache, or with ``GEOPLAN_JIT=0``, the functions are
returned as they are, interpreted: slower, never different.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ("-O2", "-shared", "-fPIC")


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    if os.environ.get("GEOPLAN_CACHE"):
        return Path(os.environ["GEOPLAN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "geoplan"


def compiled(*functions: ca.Function, differentiable: tuple[str, ...] = ()) -> tuple[ca.Function, ...]:
    """``functions`` compiled together into one shared library (or unchanged, see the module).

    Compiled functions have no derivatives, except those named in ``differentiable``, which get
    their first-order reverse mode (what an NLP solver's setup asks of its objective)."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if os.environ.get("GEOPLAN_JIT", "1") == "0" or compiler is None:
        return functions
    generator = ca.CodeGenerator("geoplan_jit.c", {"with_header": False})
    for function in functions:
        generator.add(function)
        if function.name() in differentiable:
            generator.add(function.reverse(1))  # found by ca.external under the name adj1_<name>
    source = generator.dump()
    key = hashlib.sha256("\0".join((source, ca.__version__, *FLAGS)).encode()).hexdigest()[:20]
    library = cache_dir() / f"{functions[0].name()}_{key}.so"
    try:
        if not library.exists():
            _compile(compiler, source, library)
        return tuple(ca.external(f.name(), str(library)) for f in functions)
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return functions


def _compile(compiler: str, source: str, library: Path) -> None:
    """Compile ``source`` into ``library``, atomically (parallel processes may race to it)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as work:
        c_file, so_file = Path(work) / "source.c", Path(work) / library.name
        c_file.write_text(source)
        subprocess.run([compiler, *FLAGS, "-o", str(so_file), str(c_file)], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
        os.replace(so_file, library)
