"""Scale-out on Dask: one inkjet compile spread over the workers of a ``distributed`` cluster.

``wfab compile DESIGN --target inkjet -o OUT --cluster tcp://HOST:8786`` (or ``--cluster local[:N]``), or
``wf.compile(..., client=distributed.Client(...))``. The plan is split into z-ranges; each task carries the
design as its JSON document (sampled data scattered once per job, by content hash), compiles the design's
kernel on its worker and writes its slices into the output's staging folder; the client merges the tasks'
partial sums into the manifest a single process writes, byte for byte (timings aside). Needs the optional
extra ``wfab[cluster]``. :mod:`.local` runs the same z-range tasks in this process, without Dask: every plain
inkjet compile, so ``--resume`` continues an interrupted one.
"""

from __future__ import annotations

from wfab.compilers.cluster.connect import cluster_client, local_cluster, parse_cluster, worker_specs


def run_on_cluster(plan, out, progress, client=None, cluster=None, force: bool = False, resume: bool = False):
    """Run a validated plan on ``client`` (a ``distributed.Client``) or on the cluster named by ``cluster``
    (``local[:N]`` or a scheduler address); the manifest of the finished output."""
    from wfab.compilers.cluster.job import ClusterJob

    if client is not None:
        return ClusterJob(plan, out, client, progress, force, resume).execute()
    with cluster_client(cluster) as connected:
        return ClusterJob(plan, out, connected, progress, force, resume).execute()


__all__ = ["cluster_client", "local_cluster", "parse_cluster", "run_on_cluster", "worker_specs"]
