"""Resumable inkjet compiles in this process: the cluster job's z-ranges, run one after another here.

Every plain inkjet compile runs this way (``wfab compile DESIGN --target inkjet -o OUT``), so a compile
that is stopped leaves what it finished where ``wfab compile ... --resume`` can find it:

- The staging folder ``.<out>.partial-local-<job key>`` (hidden, beside the output; the key names the
  design, options, target and output) holds each finished z-range's slices, named by layer, and its record
  (:mod:`wfab.compilers.cluster.records`): label counts, slice sizes, fidelity partial sums and, for error
  diffusion and the colour top view, the state the next z-range continues from. The output itself appears
  only when every range is done, by renaming a second staged folder (:func:`~wfab.compilers.staging
  .staged_output`), so nothing at ``out`` ever looks complete before it is.
- Z-ranges are whole slabs of the single-process schedule (``RANGE_SLABS`` slabs each), so a range's slab
  launches are those of one long run and the slice writer keeps its pipeline full within a range.
- ``--resume`` keeps the finished ranges whose slices are in place (for error diffusion the leading run whose
  carried state is on disk) and computes the rest; the result equals an uninterrupted compile byte for byte
  (every slice, and ``manifest.json`` but its timings).
- Without ``--resume`` a stale staging folder of the same job (left by a killed process) is removed with a
  one-line notice, and Ctrl-C or an error removes the compile's own work, as a cancelled compile always
  did. With ``--resume`` Ctrl-C and failures outside the design keep the finished ranges for the next
  ``--resume``; bad input (a typed wfab error about the design or options) still removes them.
"""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import replace
from pathlib import Path

from wfab.compilers.cluster.job import ClusterJob, job_key
from wfab.compilers.cluster.task import JobSpec, compile_range, summary
from wfab.compilers.contract import Manifest, Progress
from wfab.compilers.inkjet.slab_kernel import TILE
from wfab.compilers.shared.png_stack import pick_compressor
from wfab.compilers.shared.voxel_run import slab_plan
from wfab.errors import CompileCancelled, OutputError, PlanError
from wfab.kernels.schedule import split_layers

RANGE_SLABS = 4  # slabs per z-range: how much work a stop can lose, against one pipeline drain per range
_LOG = logging.getLogger("wfab.compile")


def local_ranges(plan) -> list[tuple[int, int]]:
    """The z-ranges of a local job: runs of ``RANGE_SLABS`` whole slabs of the single-process schedule."""
    slabs = slab_plan(plan, TILE, plan.options.dither == "error-diffusion")
    parts = -(-len(slabs) // RANGE_SLABS)
    return split_layers(slabs.layers, parts, slabs.slab_layers)


def staging_folder(out: Path, key: str) -> Path:
    """The staging folder of the local job ``key`` writing ``out``."""
    return out.parent / f".{out.name}.partial-local-{key}"


class LocalJob(ClusterJob):
    """One inkjet plan compiled in this process, z-range by z-range, with records for ``--resume``.

    Args:
        plan: A validated inkjet plan.
        out: The output folder (absolute; checked by the caller).
        progress: ``progress(stage, fraction)``.
        force: Replace a previous wfab output.
        resume: Continue from the records of an interrupted compile of the same job, and keep this one's
            records if it is interrupted.
    """

    def __init__(self, plan, out: Path, progress: Progress, force: bool = False, resume: bool = False):
        super().__init__(plan, out, None, progress, force, resume)
        self.ranges = local_ranges(plan)
        self.resumed = 0

    def _job_spec(self) -> JobSpec:
        """The job's key and staging folder (no JSON document: nothing leaves this process)."""
        nz = self._check_digits()
        document = {"key": self.plan.design.key}
        options = replace(self.plan.options, compressor=pick_compressor(self.plan.options.compressor).name)
        key = job_key(document, options, self.plan.target, self.out)
        return JobSpec(key, document, options, str(staging_folder(self.out, key)), nz)

    def execute(self) -> Manifest:
        """Run every unfinished z-range, merge, rename; the manifest of the finished output.

        Raises:
            CompileCancelled: Ctrl-C (the finished ranges are kept only with ``resume``).
        """
        try:
            return super().execute()
        except BaseException as error:
            if self.resume:
                raise
            shutil.rmtree(self.staging, ignore_errors=True)
            if isinstance(error, KeyboardInterrupt):
                raise CompileCancelled("compile cancelled; no output was written", str(self.out),
                                       "run it again (with --resume from the start, a Ctrl-C keeps the "
                                       "finished layers for the next --resume)") from error
            raise

    def _prepare_staging(self) -> dict[int, dict]:
        if self.staging.exists() and not self.resume:
            _LOG.warning("wfab: removed the unfinished work of an interrupted compile of the same job (%s); "
                         "pass --resume to continue such a compile instead", self.staging.name)
        done = super()._prepare_staging()
        self.resumed = len(done)
        return done

    def _run_tasks(self, done: dict[int, dict]) -> list[dict]:
        """Run the unfinished z-ranges in order (each continuing from the one below where layers carry state)."""
        chained, kernel = self._chained(), None
        records, below = dict(done), None
        for k0, k1 in self.ranges:
            if k0 in done:
                below = done[k0]
                self._fractions[k0] = 1.0
                continue
            if kernel is None:
                from wfab.compilers.inkjet.slab_kernel import InkjetKernel

                kernel = InkjetKernel(self.plan)
            below = self._compile_range(kernel, (k0, k1), below if chained else None)
            records[k0] = summary(below, k1 == self.job.layers)
            self._fractions[k0] = 1.0
            self._report()
        return [records[k0] for k0, _ in self.ranges]

    def _compile_range(self, kernel, z_range: tuple[int, int], below: dict | None) -> dict:
        """One z-range's record; a file system failure (the folder vanished or filled up) is an OutputError."""
        try:
            return compile_range(self.job, self.plan, kernel, z_range, below, self._range_progress(z_range[0]),
                                 time.perf_counter())
        except OSError as error:
            raise OutputError(f"cannot write the slices: {error.strerror or error}", str(self.staging),
                              "check that the output folder stays in place and its disk has room, then run "
                              "again") from error

    def _range_progress(self, k0: int) -> Progress:
        """``progress`` of one z-range, reported as the whole job's."""
        def report(stage: str, fraction: float) -> None:
            self._fractions[k0] = float(fraction)
            self._report()
        return report

    def _task_timings(self, records: list[dict]) -> dict:
        return {"local_tasks": len(records), "resumed_tasks": self.resumed}


def run_locally(plan, out: Path, progress: Progress, force: bool = False, resume: bool = False) -> Manifest:
    """Run a validated inkjet plan in this process, resumably (see the module's docstring).

    Raises:
        PlanError: The plan is not an inkjet plan.
    """
    if plan.target != "inkjet":
        raise PlanError(f"resuming supports the inkjet target, not {plan.target!r}", "--resume",
                        "compile this target without --resume")
    return LocalJob(plan, out, progress, force, resume).execute()
