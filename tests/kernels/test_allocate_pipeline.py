"""The pipelined CPU error diffusion (pairs of layers on two threads) against the one-thread scan's order.

Besides real threads, a one-thread executor runs the bands in the most hostile order the dependency rules
allow (a following layer as soon as it may, before the layer below goes on), so a rule that lets a band start
too early changes labels deterministically; the tests loosening each rule show that this is seen.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
import warp as wp

from wfab.kernels.allocate import diffusion_pipeline as dp
from wfab.kernels.allocate import make_allocator

wp.config.quiet = True


class EagerFollowers(dp.LayerPipeline):
    """One thread; at each step the deepest-layer band whose rows below are done runs first."""

    def run(self, inside, z0):
        queues = self.work(inside, z0)
        done = [0] * inside.shape[0]
        while any(queues):
            ready = [q for q in queues if q and (q[0].layer == 0 or done[q[0].layer - 1] >= q[0].rows_below)]
            assert ready, "the bands' dependencies deadlock"
            thread = max((queues.index(q) for q in ready), key=lambda t: queues[t][0].layer)
            band = queues[thread].pop(0)
            self.scan(band.layer, band.r0, band.r1, band.carries, thread)
            done[band.layer] = band.r1
        return 0.0  # no helper threads


def body(kind: str, shape, rng) -> np.ndarray:
    """Inside masks: full, holes (partial stencils), a step and a dome (top surfaces inside the grid: row
    carries), an empty layer (carries wait), a layer that shrinks under its neighbour (uncovered voxels)."""
    inside = np.ones(shape, np.uint8)
    if kind == "holes":
        inside = (rng.random(shape) < 0.7).astype(np.uint8)
    elif kind == "step":
        inside[shape[0] // 2:, :, shape[2] // 2:] = 0
    elif kind == "dome":
        z, y, x = np.ogrid[: shape[0], : shape[1], : shape[2]]
        radii = ((x - shape[2] / 2) / (shape[2] / 2)) ** 2 + ((y - shape[1] / 2) / (shape[1] / 2)) ** 2
        inside = (radii + (z / shape[0]) ** 2 <= 1).astype(np.uint8)
    elif kind == "empty layer":
        inside[3] = 0
        inside[5, :2, :] = 0
    return inside


def design(kind: str, shape, k: int, seed: int):
    rng = np.random.default_rng(seed)
    fractions = rng.dirichlet([0.6] * k, shape).astype(np.float32)
    fractions[rng.random((*shape, k)) < 0.15] = 0
    return fractions, body(kind, shape, rng)


def labels_of(fractions, inside, slab_layers, schedule, pipeline=None, **options):
    alloc = make_allocator("error-diffusion", inside.shape, fractions.shape[-1], seed=3, device="cpu",
                           validate=False, schedule=schedule, **options)
    if pipeline is not None:
        alloc.pipeline = pipeline
    return np.concatenate([alloc.allocate(fractions[z:z + slab_layers], inside[z:z + slab_layers], z)
                           for z in range(0, inside.shape[0], slab_layers)])


@pytest.mark.parametrize("kind,shape,k", [("full", (9, 7, 10), 2), ("holes", (8, 9, 11), 3),
                                          ("step", (9, 8, 12), 1), ("dome", (10, 9, 13), 2),
                                          ("empty layer", (8, 6, 7), 4)])
def test_pipelined_labels_equal_the_sequential_scan(kind, shape, k):
    """Real threads and the hostile one-thread order, any band height and slab size: the sequential bytes."""
    fractions, inside = design(kind, shape, k, seed=len(kind) + k)
    for jitter in (0.0, 0.05):
        expected = labels_of(fractions, inside, shape[0], "sequential", jitter=jitter)
        for slab_layers, band_rows in ((shape[0], 1), (3, 2), (4, 3)):
            for pipeline in (EagerFollowers, dp.LayerPipeline):
                got = labels_of(fractions, inside, slab_layers, "pipelined", pipeline, jitter=jitter, threads=2,
                                band_rows=band_rows)
                np.testing.assert_array_equal(got, expected, err_msg=f"{pipeline.__name__} {slab_layers=} "
                                                                     f"{band_rows=} {jitter=}")


def test_auto_schedule_on_two_threads_counts_tiles_as_the_sequential_scan():
    shape = (12, 40, 33)
    fractions, inside = design("dome", shape, 3, seed=9)
    options = dict(seed=5, device="cpu", validate=False)
    sequential = make_allocator("error-diffusion", shape, 3, schedule="sequential", **options)
    pipelined = make_allocator("error-diffusion", shape, 3, threads=2, band_rows=4, **options)
    assert pipelined.schedule == "pipelined"
    for z0 in (0, 8):
        expected, expected_counts = sequential.allocate_counting(fractions[z0:z0 + 8], inside[z0:z0 + 8], z0, 8)
        got, counts = pipelined.allocate_counting(fractions[z0:z0 + 8], inside[z0:z0 + 8], z0, 8)
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(counts, expected_counts)
    assert pipelined.helper_seconds > 0


def test_following_layers_from_the_mask():
    """Pairs of layers of one row order follow; not across a flip, over uncovered voxels or an empty layer."""
    inside = np.ones((8, 5, 6), np.uint8)
    np.testing.assert_array_equal(dp.following_layers(inside, 0), [0, 1, 0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(dp.following_layers(inside, 1), [0, 0, 1, 0, 1, 0, 1, 0])
    inside[3, 2, 3] = 0  # a hole above an inside voxel: its four sides still cover it
    assert dp.following_layers(inside, 0)[3]
    inside[5, 1:4, 2:5] = 0  # the middle voxel of layer 4 under it has no inside voxel in its plus stencil
    inside[6] = 0
    np.testing.assert_array_equal(dp.following_layers(inside, 0), [0, 1, 0, 1, 0, 0, 0, 0])


@pytest.mark.parametrize("loosened", ["rows", "flips", "carries"])
def test_a_loosened_dependency_rule_is_caught(monkeypatch, loosened):
    """Each rule is needed: letting a band start one row early, a layer follow across a row-order flip, or
    over uncovered voxels (carries) changes the labels in the hostile order, and the comparison sees it."""
    fractions, inside = design("step", (42, 8, 12), 2, seed=1)  # the step's top: layers 20 and 21 (a pair)
    expected = labels_of(fractions, inside, 42, "sequential")
    real_following = dp.following_layers
    if loosened == "rows":
        monkeypatch.setattr(dp, "rows_needed", lambda r1, ny: min(r1, ny))
    elif loosened == "flips":
        monkeypatch.setattr(dp, "following_layers", lambda mask, z0: np.arange(len(mask)) > 0)
    else:
        monkeypatch.setattr(dp, "following_layers",
                            lambda mask, z0: real_following(np.ones_like(mask), z0) & mask.any(axis=(1, 2)))
    got = labels_of(fractions, inside, 42, "pipelined", EagerFollowers, threads=2, band_rows=1)
    assert (got != expected).any()


def test_bands_of_a_following_layer_end_a_row_earlier():
    assert dp.bands(10, 4, False) == [(0, 4), (4, 8), (8, 10)]
    assert dp.bands(10, 4, True) == [(0, 3), (3, 7), (7, 10)]
    assert dp.bands(3, 8, True) == [(0, 3)]


@pytest.mark.parametrize("options", [{"threads": 0}, {"band_rows": 0}, {"schedule": "threads"}])
def test_bad_pipeline_options_are_plan_errors(options):
    from wfab.errors import PlanError

    with pytest.raises(PlanError):
        make_allocator("error-diffusion", (4, 5, 6), 2, device="cpu", **options)


def test_one_thread_or_sequential_is_the_one_launch_scan():
    assert make_allocator("error-diffusion", (4, 5, 6), 2, device="cpu", threads=1).schedule == "sequential"
    assert make_allocator("error-diffusion", (4, 5, 6), 2, device="cpu", threads=2).schedule == "pipelined"


@pytest.mark.parametrize("where", ["before the first band", "after the first band"])
def test_an_interrupt_of_the_calling_thread_leaves_no_helper_waiting(monkeypatch, where):
    """Ctrl-C lands on the calling thread at any moment (here: as it starts, or once it has scanned a band):
    run() raises it after the helper has stopped; a helper left waiting on a band that will never come keeps
    the process from ending after `wfab: compile cancelled`."""
    scanned = []
    pipeline = dp.LayerPipeline(scan=lambda layer, r0, r1, carries, thread: scanned.append((thread, layer)),
                                threads=2, band_rows=4)
    real = pipeline._work

    def interrupted(thread, queue):
        if thread == 0:
            if where == "after the first band":
                real(thread, queue[:1])
            raise KeyboardInterrupt
        real(thread, queue)

    monkeypatch.setattr(pipeline, "_work", interrupted)
    try:
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(np.ones((4, 16, 8), bool), 0)
        helpers = [t for t in threading.enumerate() if t.name.startswith("wfab-diffusion")]
        assert not helpers, "a helper thread is still waiting"
        assert all(layer % 2 == 1 for thread, layer in scanned if thread == 1)
    finally:
        pipeline._fail(KeyboardInterrupt())  # frees a helper a broken run() left waiting, so the suite can end
