"""The client half of a cluster compile: split an inkjet plan along z, run the z-ranges on Dask workers,
merge their records into the same slice stack and manifest a single process writes, then rename.

- Z-ranges start on multiples of the fidelity window (8 layers) and depend only on the grid, never on the
  cluster, so ``--resume`` finds the same tasks with any number of workers.
- Stochastic and blue-noise layers are independent: every range runs at once. Error diffusion (and the
  colour top view of the fidelity report) carries state from layer k to k + 1: range i then runs after
  range i - 1 and starts from its carried state (a chain of dependent tasks), so labels equal a single run's.
- The staging folder ``.<out>.partial-cluster-<job key>`` sits beside the output on storage every worker
  sees; workers write slices there, named by layer. Only when every task succeeded does the client move
  them into the output's own staged folder (renumbered past dropped empty layers, padded to
  ``min_slices``), write the archive and manifest there and rename it to the output
  (:func:`~wfab.compilers.staging.staged_output`). Bad input (a typed wfab error) removes the job's folder;
  anything else (Ctrl-C, a lost client or cluster) keeps it for ``--resume``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wfab.compilers.cluster.code_identity import loaded_sources
from wfab.compilers.cluster.data import pack_design_data
from wfab.compilers.cluster.records import (
    finished_records,
    fsync_folder,
    record_path,
    recorded_slices,
    records_folder,
    resumable,
    slice_problem,
)
from wfab.compilers.cluster.task import DIGITS, PROGRESS_TOPIC, JobSpec, run_range, slice_name, summary
from wfab.compilers.contract import Manifest, Progress
from wfab.compilers.inkjet.compiler import InkjetRun
from wfab.compilers.inkjet.slab_kernel import TILE
from wfab.compilers.shared.materials import palette_rgba
from wfab.compilers.shared.png_stack import encode_slice, palette_lut, pick_compressor
from wfab.compilers.shared.voxel_run import VoxelRun
from wfab.compilers.staging import check_output_target, current_umask, staged_output
from wfab.errors import CompileCancelled, PlanError, WfabError
from wfab.kernels.schedule import split_layers

MAX_TASKS = 256  # z-ranges per job (fewer when the grid has fewer 8-layer windows)
STAGE = "sample+allocate"


class ClusterError(WfabError, RuntimeError):
    """A cluster compile could not finish for reasons outside the design (workers lost, cluster gone)."""


class StackSummary:
    """What the manifest needs of a slice stack written by many tasks (the slice writer's attributes)."""

    def __init__(self, voxel_counts: np.ndarray, first_layer: int, encode_seconds: float, write_seconds: float):
        self.voxel_counts, self.first_layer = voxel_counts, first_layer
        self.encode_seconds, self.write_seconds = encode_seconds, write_seconds


class _MergedInkjetRun(InkjetRun):
    """The inkjet manifest writer over merged results (no kernel: the workers ran it)."""

    def __init__(self, plan, out: Path, voxels: VoxelRun):
        self.plan, self.out, self.voxels = plan, out, voxels


def remove_job_folder(staging: Path, tries: int = 100) -> None:
    """Remove a job's staging folder although tasks still running elsewhere may be making their work folders in it
    (a job that failed leaves the other running tasks going): a pass that meets a folder made after it listed
    the contents leaves that part behind, so pass again until it is gone. Tasks never make the staging or
    records folder (only folders inside them), so once a pass removes it nothing brings it back."""
    for _ in range(tries):
        shutil.rmtree(staging, ignore_errors=True)
        if not staging.exists():
            return
        time.sleep(0.01)


def job_key(document: dict, options, target: str, out: Path) -> str:
    """The content key of a cluster compile: same design, options, target and output give the same key."""
    text = json.dumps([document["key"], repr(options), target, str(out)])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ClusterJob:
    """One inkjet plan compiled on a Dask cluster into ``out``.

    Args:
        plan: A validated inkjet plan.
        out: The output folder (absolute; checked by the caller).
        client: A ``distributed.Client``.
        progress: ``progress(stage, fraction)``, fed from every worker.
        force: Replace a previous wfab output.
        resume: Continue a job whose client stopped, from the task records in its staging folder.
    """

    def __init__(self, plan, out: Path, client, progress: Progress, force: bool = False, resume: bool = False):
        if plan.target != "inkjet":
            raise PlanError(f"cluster compiles support the inkjet target, not {plan.target!r}", "--cluster",
                            "compile this target without --cluster")
        self.plan, self.out, self.client, self.progress = plan, Path(out), client, progress
        self.force, self.resume = force, resume
        self.job = self._job_spec()
        self.staging = Path(self.job.staging)
        self.ranges = split_layers(self.job.layers, MAX_TASKS, TILE)
        self._fractions: dict[int, float] = {}
        self._lock = threading.Lock()

    def _job_spec(self) -> JobSpec:
        from wfab.design_files import from_json, to_json

        nz = self._check_digits()
        document = to_json(self.plan.design)
        if from_json(document, "cluster job").key != self.plan.design.key:
            raise PlanError("the design does not survive its JSON document, so workers cannot rebuild it",
                            self.plan.design.node.label(), "compile it without --cluster")
        options = replace(self.plan.options, compressor=pick_compressor(self.plan.options.compressor).name)
        key = job_key(document, options, self.plan.target, self.out)
        staging = self.out.parent / f".{self.out.name}.partial-cluster-{key}"
        return JobSpec(key, document, options, str(staging), nz, loaded_sources())  # workers compare

    def _check_digits(self) -> int:
        """The grid's layer count, checked to fit the slice names' digits."""
        nz = self.plan.grid_zyx[0]
        if nz + self.plan.options.min_slices >= 10 ** DIGITS:
            raise PlanError(f"more than {10 ** DIGITS} slices do not fit {DIGITS} digits", str(self.out),
                            "use a coarser layer height")
        return nz

    def execute(self) -> Manifest:
        """Run every task, merge, rename; the manifest of the finished output."""
        started = time.perf_counter()
        check_output_target(self.out, self.force)
        done = self._prepare_staging()
        try:
            records = self._run_tasks(done)
            manifest = self._finish(records, started)
        except WfabError as error:
            if not isinstance(error, (ClusterError, CompileCancelled)):
                remove_job_folder(self.staging)
            raise
        except KeyboardInterrupt as interrupt:
            raise CompileCancelled("compile cancelled; no output was written (finished tasks are kept)",
                                   str(self.out), "run the same compile with --resume to continue") from interrupt
        manifest.out = str(self.out)
        return manifest

    def _prepare_staging(self) -> dict[int, dict]:
        """The staging folder, fresh or (resuming) with the records of the tasks already finished."""
        if self.staging.exists() and not self.resume:
            shutil.rmtree(self.staging)
        records_folder(self.staging).mkdir(parents=True, exist_ok=True)
        self.staging.chmod(0o777 & ~current_umask())
        if not self.resume:
            return {}
        return resumable(finished_records(self.staging, self.job.options.prefix, DIGITS), self.ranges,
                         self._chained())

    def _run_tasks(self, done: dict[int, dict]) -> list[dict]:
        """Submit the unfinished z-ranges (chained where layers carry state) and gather every record."""
        from distributed import KilledWorker, as_completed

        chained = self._chained()
        payloads = pack_design_data(self.plan.design) if len(done) < len(self.ranges) else []
        data = self.client.scatter(payloads) if payloads else []
        futures, below = [], None  # the client keeps summaries only: carried states are released once used
        for k0, k1 in self.ranges:
            if k0 in done:
                below = done[k0]
                self._fractions[k0] = 1.0
                continue
            below = self.client.submit(run_range, self.job, k0, k1, data, below if chained else None,
                                       key=f"wfab-{self.job.key}-{k0:07d}", pure=False)
            futures.append(self.client.submit(summary, below, k1 == self.job.layers,
                                              key=f"wfab-summary-{self.job.key}-{k0:07d}", pure=False))
        self._report()
        self.client.subscribe_topic(PROGRESS_TOPIC, self._on_event)
        records = dict(done)
        try:
            for future in as_completed(futures):
                record = future.result()
                records[int(record["k0"])] = record
                with self._lock:
                    self._fractions[int(record["k0"])] = 1.0
                self._report()
        except KilledWorker as error:
            raise ClusterError(f"workers died running {error.task}; finished tasks are kept", str(self.out),
                               "check the workers' memory and logs, then run again with --resume") from error
        except BaseException:
            self.client.cancel(futures)  # before the caller may remove the staging folder
            raise
        finally:
            self.client.unsubscribe_topic(PROGRESS_TOPIC)
        return [records[k0] for k0, _ in self.ranges]

    def _chained(self) -> bool:
        options = self.plan.options
        return options.dither == "error-diffusion" or (self.plan.color and options.fidelity)

    def _on_event(self, event) -> None:
        _, message = event
        if isinstance(message, dict) and message.get("job") == self.job.key:
            with self._lock:
                k0 = int(message["k0"])
                self._fractions[k0] = max(self._fractions.get(k0, 0.0), float(message["fraction"]))
            self._report()

    def _report(self) -> None:
        """Layers done over the whole job (events arrive on the client's event-loop thread: one call at a time)."""
        with self._lock:
            done = sum((k1 - k0) * self._fractions.get(k0, 0.0) for k0, k1 in self.ranges)
            self.progress(STAGE, done / max(1, self.job.layers))

    def _finish(self, records: list[dict], started: float) -> Manifest:
        """Move the slices into the output's own staged folder (renumbered, padded), merge the sums, write the
        archive and manifest; the output appears when that folder is renamed, then the job's folder goes."""
        self.progress("encode", 0.0)
        voxels = VoxelRun(self.plan, None, self.progress, TILE)
        voxels.absorb([record["partial"] for record in records], records[-1].get("carry"))
        with staged_output(self.out, self.force, inside=self.staging) as final:  # removed with the job's
            files, stack = self._arrange_slices(records, final)
            manifest = _MergedInkjetRun(self.plan, self.out, voxels)._manifest(final, files, stack, started)
            manifest.data["timings"].update(self._task_timings(records))
            manifest.data["png_compressor"] = self.job.options.compressor  # slice bytes depend on it
            manifest.write(final / "manifest.json")
        remove_job_folder(self.staging)  # a duplicate of a finished task may still be running
        self.progress("encode", 1.0)
        return manifest

    def _task_timings(self, records: list[dict]) -> dict:
        """What the manifest's timings say of the tasks."""
        return {"cluster_tasks": len(records), "cluster_task_wall_s": float(sum(float(r["wall_s"]) for r in records))}

    def _arrange_slices(self, records: list[dict], final: Path) -> tuple[list[Path], StackSummary]:
        """The slice files moved into ``final``: empty end layers dropped and the rest renumbered (unless
        ``keep_empty``), empty slices added up to ``min_slices``; and the stack's counts."""
        options, (nz, ny, nx) = self.job.options, self.plan.grid_zyx
        nonempty = np.concatenate([np.asarray(r["nonempty"], bool) for r in records])
        counts = np.sum([np.asarray(r["counts"], np.int64) for r in records], axis=0)
        first, last = 0, nz - 1
        if not options.keep_empty:
            filled = np.flatnonzero(nonempty)
            first, last = (int(filled[0]), int(filled[-1])) if filled.size else (nz, nz - 1)
        files = self._move(first, last, final, recorded_slices(records))
        counts[0] -= (nz - len(files)) * ny * nx
        files += self._pad(len(files), (ny, nx), final)
        counts[0] += (len(files) - (last - first + 1)) * ny * nx
        encode = sum(float(r["encode_thread_s"]) for r in records)
        return files, StackSummary(counts, first, encode, sum(float(r["write_thread_s"]) for r in records))

    _place = staticmethod(os.replace)  # how a slice goes from the job's folder into the output's

    def _move(self, first: int, last: int, final: Path, recorded: dict[int, tuple[int, int | None]]) -> list[Path]:
        """Layers ``first..last`` moved into ``final`` as slices ``0..last - first``, each checked against what
        its z-range recorded (size, CRC-32), so the output holds exactly the bytes the tasks wrote.

        Raises:
            ClusterError: A slice changed after its z-range was recorded (its record is removed, so
                ``--resume`` computes that range again).
        """
        prefix, files = self.job.options.prefix, []
        for layer in range(first, last + 1):
            target = final / slice_name(prefix, layer - first)
            self._place(self.staging / slice_name(prefix, layer), target)
            problem = slice_problem(target, *recorded[layer])
            if problem is not None:
                self._forget_range_of(layer)
                raise ClusterError(f"the slice of layer {layer} changed after its z-range was recorded: {problem}",
                                   str(self.staging / slice_name(prefix, layer)),
                                   "run the same compile again with --resume (that z-range is computed again)")
            files.append(target)
        return files

    def _forget_range_of(self, layer: int) -> None:
        """Remove the record of the z-range holding ``layer``."""
        k0 = next(k0 for k0, k1 in self.ranges if k0 <= layer < k1)
        record_path(self.staging, k0).unlink(missing_ok=True)
        fsync_folder(records_folder(self.staging))

    def _pad(self, count: int, plane: tuple[int, int], final: Path) -> list[Path]:
        """Empty slices after the ``count`` written, up to ``min_slices``."""
        missing = self.job.options.min_slices - count
        if missing <= 0:
            return []
        lut = palette_lut(palette_rgba(self.plan.materials))
        empty = encode_slice(np.zeros(plane, np.uint8), lut, pick_compressor(self.job.options.compressor))
        paths = [final / slice_name(self.job.options.prefix, count + i) for i in range(missing)]
        for path in paths:
            path.write_bytes(empty)
        return paths
