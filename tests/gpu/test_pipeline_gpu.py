"""CUDA against the CPU device for the shared pipeline's kernel families and the raster target."""

import hashlib

import numpy as np
import pytest

import wfab as wf

pytestmark = pytest.mark.gpu
PITCH = (25.4 / 600, 25.4 / 300, 0.027)


def graded_bar():
    return wf.box((16, 5, 2)).with_attribute("shore_hardness", wf.linear(65, 85, (-7, 0, 0), (7, 0, 0)))


def test_layers_match_cpu():
    design = graded_bar()
    layers = wf.LayerGrid.covering(design, 0.05, [0.1, 0.5, 0.9])
    cpu = list(wf.sample_layers(design, layers, ["shore_hardness"], device="cpu"))
    gpu = list(wf.sample_layers(design, layers, ["shore_hardness"], device="cuda:0"))
    for a, b in zip(cpu, gpu, strict=True):
        np.testing.assert_allclose(b.sdf, a.sdf, atol=1e-5)
        np.testing.assert_allclose(b.values["shore_hardness"], a.values["shore_hardness"], atol=1e-4)


def test_polyline_matches_cpu():
    design = graded_bar()
    path = [(-8, 0, 0.5), (8, 0, 0.5), (8, 2, 0.5)]
    cpu = wf.sample_polyline(design, path, ["shore_hardness"], step=0.3, device="cpu")
    gpu = wf.sample_polyline(design, path, ["shore_hardness"], step=0.3, device="cuda:0")
    np.testing.assert_allclose(gpu.values["shore_hardness"], cpu.values["shore_hardness"], atol=1e-4)


def _hashes(out):
    return {p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*.tif"))}


@pytest.mark.parametrize("depth", [1, 8])
def test_raster_is_identical_on_cuda(tmp_path, depth):
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.4, vero=0.6)
    design = wf.box((10, 4, 1.2)).with_attribute("volume_fractions", wf.linear(soft, rigid, (-5, 0, 0), (5, 0, 0)))
    voxel = (PITCH[0] * 2, PITCH[1], PITCH[2] * 2)
    for device in ("cpu", "cuda"):
        wf.compile(design, "raster", tmp_path / device, voxel=voxel, device=device, seed=3, depth=depth)
    assert _hashes(tmp_path / "cpu") == _hashes(tmp_path / "cuda") and _hashes(tmp_path / "cpu")
