"""Reaching a Dask cluster: ``tcp://HOST:8786`` (a running scheduler) or ``local[:N]`` (processes here).

A local cluster runs one worker process per GPU when the machine has CUDA devices, each seeing only its
card (``CUDA_VISIBLE_DEVICES``), so one compile spreads over every GPU of the host through the same code
path as a remote cluster; without GPUs it runs ``N`` worker processes (default: half the cores) that share
the cores between them. Every worker runs one task at a time; a task uses its share of the cores for its
slab and PNG threads (``WFAB_CLUSTER_THREADS``).
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

from wfab.errors import MissingDependencyError, PlanError

THREADS_ENV = "WFAB_CLUSTER_THREADS"
LOCAL_RESTART_WAIT = "300s"  # how long a local cluster waits for a dead worker's nanny to restart it
_LOCAL = re.compile(r"^local(?::(\d+))?$")


def require_distributed():
    """The ``distributed`` module, or a clear error naming the extra that installs it."""
    try:
        import distributed
    except ImportError as error:
        raise MissingDependencyError("cluster compiles need Dask distributed", "--cluster",
                                     "pip install 'wfab[cluster]'") from error
    return distributed


def cuda_device_count() -> int:
    """CUDA devices this process sees (0 without a driver)."""
    from wfab.kernels.device import init_warp

    init_warp()
    import warp as wp

    return int(wp.get_cuda_device_count())


def worker_specs(count: int | None, gpus: int, cores: int) -> dict[str, dict]:
    """Nanny specs of a local cluster: ``count`` workers (default one per GPU, else half the cores), each
    pinned to one GPU when there are GPUs, each with its share of the cores."""
    from distributed import Nanny

    count = count or gpus or max(1, cores // 2)
    if count < 1:
        raise PlanError(f"a local cluster needs at least one worker, got {count}", "--cluster", "use local:1 or more")
    threads = max(1, cores // count)
    specs = {}
    for index in range(count):
        env = {THREADS_ENV: str(threads)}
        if gpus:
            env["CUDA_VISIBLE_DEVICES"] = str(index % gpus)
        specs[f"wfab-{index}"] = {"cls": Nanny, "options": {"nthreads": 1, "env": env, "silence_logs": logging.ERROR}}
    return specs


def local_cluster(count: int | None = None, gpus: int | None = None):
    """A ``SpecCluster`` of local worker processes (see :func:`worker_specs`); close it when done."""
    require_distributed()
    from distributed import Scheduler, SpecCluster

    gpus = cuda_device_count() if gpus is None else gpus
    try:
        import bokeh  # noqa: F401  (the dashboard needs it)
        dashboard = ":0"
    except ImportError:
        dashboard = None
    scheduler = {"cls": Scheduler, "options": {"dashboard_address": dashboard}}
    specs = worker_specs(count, gpus, os.cpu_count() or 1)
    template = next(iter(specs.values()))  # what scale() adds (same env as worker 0)
    import dask

    # The memory manager's ReduceReplicas drops a worker's copy of the job's sampled data between its tasks,
    # so the next task there fetches it again: off, each worker receives each datum once.
    with dask.config.set({"distributed.scheduler.active-memory-manager.start": False}):
        return SpecCluster(workers=specs, scheduler=scheduler, worker=template, silence_logs=logging.ERROR,
                           name="wfab")


def parse_cluster(spec: str) -> tuple[str, int | None]:
    """``("local", N or None)`` or ``("remote", None)`` for a ``--cluster`` value.

    Raises:
        PlanError: The value is neither ``local[:N]`` nor a scheduler address.
    """
    match = _LOCAL.match(spec.strip())
    if match:
        count = int(match.group(1)) if match.group(1) else None
        if count == 0:
            raise PlanError("local:0 has no workers", "--cluster", "use local:1 or more")
        return "local", count
    if re.match(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s]+$", spec.strip()):
        return "remote", None
    raise PlanError(f"--cluster {spec!r} is neither local[:N] nor a scheduler address", "--cluster",
                    "give local, local:4 or tcp://HOST:8786")


@contextmanager
def cluster_client(spec) -> Iterator[object]:
    """A ``distributed.Client`` for a ``--cluster`` value (a local cluster is closed afterwards)."""
    distributed = require_distributed()
    kind, count = parse_cluster(spec)
    import dask

    # A local cluster closes the nanny of a worker that died when no process of that name is back within this
    # time (Dask's default, 15 s, is shorter than a worker's restart on a loaded machine): then it stays gone.
    local = kind == "local"  # (dask.config.set takes effect when made, so only made for a local cluster)
    with dask.config.set({"distributed.deploy.lost-worker-timeout": LOCAL_RESTART_WAIT}) if local else nullcontext():
        cluster = local_cluster(count) if kind == "local" else None
        try:
            client = distributed.Client(cluster if cluster is not None else spec.strip(), timeout="30s")
        except OSError as error:
            if cluster is not None:
                cluster.close()
            raise PlanError(f"cannot reach the Dask scheduler at {spec} ({error})", "--cluster",
                            "check the address and that the scheduler runs") from error
        try:
            if cluster is not None:
                client.wait_for_workers(len(cluster.worker_spec))  # every worker up before the first task
            yield client
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
