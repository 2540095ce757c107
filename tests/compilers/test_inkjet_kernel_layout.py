"""The fused inkjet kernel's two thread layouts on the CPU device: one thread per strip of patches (the CPU's,
the memoised translation chain once per grid column) and one per 8 x 8 patch (CUDA's). Every output must be
equal: labels, fractions, and the fidelity sums, float64 included (each patch sums in the same order)."""

import numpy as np
import pytest

import wfab as wf
from wfab.compilers.base import get_compiler
from wfab.compilers.inkjet.slab_kernel import InkjetKernel

PITCH = (25.4 / 600, 25.4 / 300, 0.027)
VOXEL = (PITCH[0] * 3, PITCH[1] * 2, PITCH[2] * 3)


def shore_sphere():
    """A Shore gradient (translated in the kernel: a memoised chain) on a sphere (ragged patches)."""
    return wf.sphere(1.7).with_attribute("shore_hardness", wf.linear(60.0, 90.0, (-1.7, 0, 0), (1.7, 0, 0.5)))


def fractions_with_a_hole():
    """Fractions authored per voxel, undefined (NaN) where x < 0 (label 255 there)."""
    return wf.box((3.1, 2.3, 0.5)).with_attribute("volume_fractions",
                                                  wf.fractions(vero=wf.sqrt(wf.X + 0.2 * wf.Y), agilus30=1.0))


def colour_ball():
    return wf.sphere(1.2).with_attribute("color_rgba", wf.vec4(0.5 + 0.2 * wf.X, 0.3, 0.8 - 0.2 * wf.X, 1.0))


def kernel_outputs(design, strips: bool, **options):
    compiler = get_compiler("inkjet")
    opts = compiler.make_options(voxel=VOXEL, device="cpu", gcvf=False, seed=3, **options)
    plan = compiler.plan(compiler.resolve(design, opts, None), opts)
    kernel = InkjetKernel(plan, keep_fractions=True, strips=strips)
    nz = plan.grid_zyx[0]
    return [kernel.run(z0, min(5, nz - z0), "cpu") for z0 in range(0, nz, 5)]


@pytest.mark.parametrize("make,dither", [(shore_sphere, "stochastic"), (shore_sphere, "blue-noise"),
                                         (shore_sphere, "error-diffusion"), (fractions_with_a_hole, "stochastic"),
                                         (colour_ball, "stochastic")])
def test_strips_and_patches_give_the_same_outputs(make, dither):
    strips, patches = (kernel_outputs(make(), layout, dither=dither) for layout in (True, False))
    for a, b in zip(strips, patches, strict=True):
        for name in ("labels", "inside_tiles", "realised_tiles", "wanted_tiles", "fractions", "rgba"):
            first, second = getattr(a, name), getattr(b, name)
            if first is None:
                assert second is None
            else:
                np.testing.assert_array_equal(first, second, err_msg=name)
    labels = np.concatenate([a.labels for a in strips])
    assert (labels > 0).any()
    if make is fractions_with_a_hole:
        assert (labels == 255).any() and (labels == 1).any()  # undefined and defined voxels both exercised
    else:
        assert (labels == 0).any()  # outside voxels (ragged patches) too


def test_error_diffusion_with_recycled_fraction_buffers_gives_the_same_slices(tmp_path):
    """Slabs of 8 layers reuse the fraction buffers of earlier slabs (stale values where a voxel was inside
    before and is outside now): the slices equal those of one slab with fresh buffers, byte for byte."""
    design = shore_sphere()
    stacks = {}
    for name, layers in (("recycled", 8), ("one slab", 4096)):
        wf.compile(design, "inkjet", tmp_path / name, voxel=VOXEL, device="cpu", seed=5, dither="error-diffusion",
                   gcvf=False, slab_layers=layers, workers=2)
        stacks[name] = {path.name: path.read_bytes() for path in sorted((tmp_path / name).glob("*.png"))}
    assert len(stacks["recycled"]) > 24 and stacks["recycled"] == stacks["one slab"]
