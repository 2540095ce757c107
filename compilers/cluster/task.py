"""The worker half of a cluster compile: one z-range ``[k0, k1)`` of an inkjet plan into the staging folder.

A task rebuilds the design from its JSON document (content-keyed), installs the sampled data it names,
plans and loads the design's kernel once per worker process (Warp caches the binary by key), runs the
shared voxel run over its layers and writes their slices, named by global layer, into the shared staging
folder. It returns (and writes, for ``--resume``) a record: label counts, which layers hold material, slice
sizes, the fidelity partial sums and, where layers depend on the ones below (error diffusion, colour top
view), the state the next z-range continues from. Re-running a task rewrites the same bytes, so a task
retried after its worker died leaves the same output.
"""

from __future__ import annotations

import os
import secrets
import shutil
import sys
import time
from collections import OrderedDict
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wfab.compilers.cluster.code_identity import check_same_code
from wfab.compilers.cluster.connect import THREADS_ENV
from wfab.compilers.cluster.data import DataPayload, install
from wfab.compilers.cluster.records import drop_carry, durable, records_folder, save_record, slice_crc32
from wfab.compilers.inkjet.options import InkjetOptions
from wfab.compilers.shared.voxel_run import FinishedSlab, VoxelRun
from wfab.errors import OutputError

DIGITS = 5  # zero-padded slice number width (the slice stack writer's default)
PROGRESS_TOPIC = "wfab-progress"
_PREPARED: OrderedDict[tuple[str, str], tuple] = OrderedDict()
_KEEP_PREPARED = 4


@dataclass(frozen=True)
class JobSpec:
    """What every task of one cluster compile shares (small: the design as JSON, no sampled data).

    Attributes:
        key: The job's content key (design key, target, options); names the staging folder.
        design: The resolved design's JSON document (:func:`wfab.design_files.to_json`).
        options: Inkjet options, the compressor resolved so client and workers deflate alike.
        staging: The staging folder (storage every worker sees at this path).
        layers: Layers of the whole grid.
        code: The client's wfab modules and their source hashes (:mod:`.code_identity`): a worker whose loaded
            modules differ refuses the task (empty for a job run in one process).
    """

    key: str
    design: dict
    options: InkjetOptions
    staging: str
    layers: int
    code: dict[str, str] = field(default_factory=dict, hash=False)


def slice_name(prefix: str, layer: int) -> str:
    """The file name of layer ``layer``'s slice before any renumbering."""
    return f"{prefix}{layer:0{DIGITS}d}.png"


def prepared(job: JobSpec):
    """The job's plan and loaded kernel in this process (kept for the next tasks of the job)."""
    from wfab.compilers.inkjet.planning import make_plan
    from wfab.compilers.inkjet.slab_kernel import InkjetKernel
    from wfab.design_files import from_json

    cache_key = (job.design["key"], repr(job.options))
    if cache_key not in _PREPARED:
        plan = make_plan(from_json(job.design, "cluster job"), job.options)
        _PREPARED[cache_key] = (plan, InkjetKernel(plan, host_labels=False))
        while len(_PREPARED) > _KEEP_PREPARED:
            _PREPARED.popitem(last=False)
    _PREPARED.move_to_end(cache_key)
    return _PREPARED[cache_key]


def _this_worker():
    """The Dask worker running this task, or None outside one (never importing Dask for an in-process run)."""
    if "distributed" not in sys.modules:
        return None
    try:
        from distributed import get_worker

        return get_worker()
    except (ImportError, ValueError):
        return None


def _progress_sender(job: JobSpec, k0: int, k1: int):
    """``progress(stage, fraction)`` that tells the client through the scheduler's event log."""
    worker = _this_worker()
    if worker is None:
        return lambda stage, fraction: None

    def send(stage: str, fraction: float) -> None:
        worker.log_event(PROGRESS_TOPIC, {"job": job.key, "k0": k0, "k1": k1, "fraction": float(fraction)})
    return send


def task_threads() -> int:
    """Threads for one task's slabs and PNG encoding: ``WFAB_CLUSTER_THREADS`` (local clusters set it), else
    this worker's share of the cores (a worker that runs several tasks at once splits them)."""
    chosen = int(os.environ.get(THREADS_ENV, "0") or 0)
    worker = _this_worker()
    concurrent = max(1, int(getattr(getattr(worker, "state", None), "nthreads", 1) or 1))
    return chosen or max(1, (os.cpu_count() or 1) // concurrent)


def run_range(job: JobSpec, k0: int, k1: int, data: list[DataPayload], below: dict | None = None) -> dict:
    """Compile layers ``[k0, k1)`` into the staging folder; ``below`` is the record of the z-range under this
    one where layers carry state upward (else ``None``). Returns the task's record."""
    started = time.perf_counter()
    staging = Path(job.staging)
    if not staging.is_dir():
        raise OutputError("the staging folder is not visible on this worker", str(staging),
                          "write the output to storage every worker mounts at the same path")
    install(data)
    plan, kernel = prepared(job)
    from wfab.compilers.inkjet.slab_kernel import TILE
    from wfab.compilers.shared import png_stack  # noqa: F401  (loaded before the check: the slices' encoder)

    if job.code:
        check_same_code(job.code, getattr(_this_worker(), "address", "this worker"))

    voxels = VoxelRun(plan, kernel, _progress_sender(job, k0, k1), TILE)
    voxels.start_range(k0, None if below is None else below["carry"])
    workers = job.options.workers or task_threads()
    written = write_range(job, plan, voxels.slabs(workers, (k0, k1)), k0, workers)
    return record_range(job, voxels, (k0, k1), written, started, below)


def record_range(job: JobSpec, voxels: VoxelRun, z_range: tuple[int, int], written: tuple, started: float,
                 below: dict | None, before: dict | None = None) -> dict:
    """Record the z-range whose slices :func:`write_range` wrote (see :mod:`.records`) and drop the carried
    state of the range below; the record. ``before`` holds ``voxels``' running totals (inside voxels, timings)
    at the range's start, for a run that did earlier ranges too (its record keeps this range's share)."""
    (k0, k1), (counts, nonempty, sizes, seconds, crcs) = z_range, written
    partial = voxels.partial(k0, k1)
    if before is not None:
        partial["inside_voxels"] -= before["inside_voxels"]
        partial["timings"] = {name: value - before["timings"][name] for name, value in partial["timings"].items()}
    record = {"k0": k0, "k1": k1, "counts": counts, "nonempty": nonempty, "slice_bytes": sizes, "slice_crc32": crcs,
              "encode_thread_s": seconds[0], "write_thread_s": seconds[1], "partial": partial,
              "carry": voxels.carry(), "wall_s": time.perf_counter() - started,
              "worker": getattr(_this_worker(), "address", "")}
    save_record(Path(job.staging), record)
    if below is not None:
        drop_carry(Path(job.staging), int(below["k0"]))
    return record


def summary(record: dict, keep_carry: bool = False) -> dict:
    """The record without its carried state (what the client gathers; the state goes task to task)."""
    return {key: value for key, value in record.items() if key != "carry" or keep_carry}


def write_range(job: JobSpec, plan, slabs: Iterable[FinishedSlab], k0: int, workers: int) -> tuple:
    """Encode the finished ``slabs`` of a z-range starting at ``k0`` in a private folder, then move them to
    their global names, durably (fsynced, renamed, the folder fsynced: the record written next may vouch for
    them); (label counts, non-empty layers, slice sizes, (encode, write) thread seconds, slice CRC-32s)."""
    from wfab.compilers.shared.materials import palette_rgba
    from wfab.compilers.shared.png_stack import SliceStackWriter

    options = job.options
    work = records_folder(Path(job.staging)) / f"work-{k0:07d}-{secrets.token_hex(4)}"
    work.mkdir()  # never parents: a staging folder the client removed stays removed
    nonempty: list[np.ndarray] = []
    try:
        with SliceStackWriter(work, options.prefix, palette_rgba(plan.materials), workers=workers, min_slices=0,
                              keep_empty=True, compressor=options.compressor) as writer:
            for slab in slabs:
                writer.write_slab(slab.labels, slab.rows, owned=True, counts=slab.counts)  # fresh per slab
                nonempty.append(slab.nonempty())
            files = writer.close()
        sizes = [path.stat().st_size for path in files]
        staging = Path(job.staging)
        moves = [(path, staging / slice_name(options.prefix, k0 + offset)) for offset, path in enumerate(files)]
        with ThreadPoolExecutor(workers, thread_name_prefix="wfab-fsync") as pool:  # fsync waits on the disk
            crcs = list(pool.map(slice_crc32, files))
            durable(moves, staging, pool.map)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    seconds = (writer.encode_seconds, writer.write_seconds)
    return writer.voxel_counts, np.concatenate(nonempty), sizes, seconds, np.asarray(crcs, np.int64)
