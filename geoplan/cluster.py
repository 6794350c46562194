"""Solving a sweep on a dask.distributed cluster (``geoplan run DIR --scheduler ADDRESS``).

Each problem is one task: the worker plans it and writes its results into the folder the client
names (workers must see the output folder, as on one machine or a shared file system), exactly
as a local run does (geoplan.batch.solve). Before the tasks, every worker builds the functions
that the sweep's distinct problem structures need, once (``Client.run``), so no task pays for
them. A worker that dies costs only its tasks: the scheduler reruns them elsewhere, once
(``distributed.scheduler.allowed-failures`` = 1 for a local cluster; give the same setting to a
scheduler of your own), and a task that fails again is reported failed. Ctrl-C cancels the
tasks not yet finished; results already written are complete. The run says where it runs: the
scheduler, its workers, and a local cluster's dashboard where bokeh (which dask's needs) is
installed.
"""

from __future__ import annotations

from .batch import Outcome

ALLOWED_FAILURES = 1  # reruns of a task whose worker died, before it is reported failed


class ClusterError(Exception):
    """The cluster cannot be used (dask missing, no scheduler at the address)."""


def solve_on_cluster(tasks: list[tuple], address: str, jobs: int) -> tuple:
    """(the outcomes of ``tasks`` (problem, folder, report) as they finish on the cluster at
    ``address`` (tcp://host:port), or on a local cluster of ``jobs`` single-threaded worker
    processes (``address`` "local"); a line saying where: the scheduler, its workers and its
    dashboard, where it has one). Raises ClusterError before solving anything."""
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ClusterError("dask.distributed is not installed (pip install 'geoplan[cluster]')") from None
    if address != "local" and not _looks_like_address(address):
        raise ClusterError("not a scheduler address; give local, or a scheduler's address such as "
                           "tcp://127.0.0.1:8786")
    refused = address != "local" and _refused(address)
    if refused:  # dask would retry for the whole timeout
        raise ClusterError(f"no scheduler answers ({refused})")
    if not tasks:  # every problem skipped (--resume): no cluster to start, nothing to send
        return iter(()), "nothing to solve, no cluster started" if address == "local" else f"nothing to send to {address}"
    cluster, dashboard = None, address == "local" and _has("bokeh")  # what dask's dashboard needs
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
            if address == "local":
                cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                       dashboard_address=":0" if dashboard else None)
            client = Client(cluster or address, timeout="10s")
    except OSError as error:
        raise ClusterError(f"no scheduler answers ({error})") from None
    return _outcomes(client, cluster, tasks, as_completed), _where(client, dashboard)


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _where(client, dashboard: bool) -> str:
    """'scheduler ADDRESS, N workers' and, with ``dashboard``, the local cluster's dashboard
    link (a scheduler of your own serves its own, at its address's port 8787 by default)."""
    count = len(client.scheduler_info().get("workers", {}))
    return (f"scheduler {client.scheduler.address}, {count} worker{'' if count == 1 else 's'}"
            + (f", dashboard {client.dashboard_link}" if dashboard else ""))


def _looks_like_address(address: str) -> bool:
    """Whether dask.distributed takes ``address`` as SCHEME://host:port (tcp if no scheme is
    given) of a scheme it knows: its own error for one it does not take is a ValueError from
    deep inside Client."""
    from distributed.comm import parse_address, parse_host_port
    from distributed.comm.registry import backends

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except (ValueError, TypeError):
        return False
    return scheme in backends and bool(location)


def _refused(address: str) -> str:
    """Why nothing listens at a tcp ``address`` when that is known at once (the host is unknown,
    or refuses the connection), else "" (also for other schemes, and hosts that do not answer:
    Client waits for them)."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    scheme, location = parse_address(address)
    if scheme != "tcp":
        return ""
    host, port = parse_host_port(location)
    try:
        socket.create_connection((host, port), timeout=1.0).close()
    except ConnectionRefusedError:
        return f"connection to {host}:{port} refused"
    except socket.gaierror:
        return f"unknown host {host}"
    except OSError:
        pass  # no answer in time: left to Client, which waits its timeout and says so
    return ""


def _outcomes(client, cluster, tasks, as_completed):
    """The generator behind solve_on_cluster: it owns the client (and the local cluster)."""
    try:
        if tasks:
            client.run(warm, _structures(tasks))
        futures = {client.submit(_solve, task, key=f"geoplan-{task[0].name}-{i}", pure=False): task
                   for i, task in enumerate(tasks)}
        try:
            for future in as_completed(futures):
                problem = futures[future][0]
                try:
                    yield future.result()
                except Exception as error:  # the worker died twice under it (KilledWorker), or a bug
                    yield Outcome(problem.name, solved=False, stderr=[
                        f"geoplan: {problem.name}: failed on the cluster: {type(error).__name__}: {error}"])
        except BaseException:  # Ctrl-C: cancel what has not finished
            client.cancel(list(futures))
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _structures(tasks: list[tuple]) -> list:
    """One problem per distinct NLP structure (planner.nlp_structure) among the tasks: what
    :func:`warm` builds."""
    from .planner import nlp_structure

    seen = {}
    for problem, _, _ in tasks:
        seen.setdefault(nlp_structure(problem), problem)
    return list(seen.values())


def warm(problems: list) -> int:
    """In a worker: build (or load from the compile cache) the NLP and kinematics of each
    problem's structure, so that its tasks find them ready. Returns how many it built."""
    from .collocation import build_nlp
    from .kinematics import kinematics
    from .planner import nlp_structure

    for p in problems:
        kinematics(p.robot)
        build_nlp(*nlp_structure(p)).solver
    return len(problems)


def _solve(task: tuple) -> Outcome:
    from .batch import solve

    _untrimmed_malloc()  # in every task, not in warm: a worker its nanny restarted was never warmed
    return solve(*task)


# glibc's mallopt parameters, and the values its dynamic thresholds reach on 64-bit machines.
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD, TRIM_THRESHOLD = 32 << 20, 64 << 20  # [bytes]


def _untrimmed_malloc() -> bool:
    """Set glibc's mmap and trim thresholds where its dynamic ones end (32 and 64 MB): a dask
    nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which freezes them at 128 and 64 kB,
    so every numpy array above 128 kB (a retiming's) is mapped, faulted in and unmapped again;
    plan() of the paper example took 25 % longer so (measured: 78 against 59 ms). Whether it
    was set (False off glibc)."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own C library
    except (OSError, AttributeError):
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
