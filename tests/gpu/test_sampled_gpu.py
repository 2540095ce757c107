"""Sampled volumes and meshes on CUDA give the CPU results (run on the GPU machine)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh
import warp as wp
from pydicom.data import get_testdata_file

import wfab as wf
from wfab.sampled import sources as sampled

pytestmark = pytest.mark.gpu
ROCKS = os.path.join(os.path.dirname(wp.__file__), "examples", "assets", "rocks.nvdb")


def both_devices(design, points, names):
    cpu = wf.sample(design, points, names, device="cpu")
    gpu = wf.sample(design, points, names, device="cuda:0")
    np.testing.assert_allclose(gpu.sdf, cpu.sdf, atol=1e-4)
    for name in names:
        np.testing.assert_array_equal(gpu.defined[name], cpu.defined[name])
        np.testing.assert_allclose(gpu.values[name], cpu.values[name], rtol=1e-5, atol=1e-4)


def test_ct_and_threshold_cpu_equals_cuda():
    ct = sampled.volume(get_testdata_file("CT_small.dcm"))
    lo, hi = ct.bounds()
    points = np.random.default_rng(0).uniform(lo - 1, hi + 1, size=(20000, 3))
    both_devices(ct, points, ["radiodensity"])
    both_devices(ct.threshold(200), points, ["radiodensity"])


def test_nanovdb_cpu_equals_cuda():
    rocks = sampled.volume(ROCKS)
    lo, hi = rocks.bounds()
    both_devices(rocks, np.random.default_rng(1).uniform(lo, hi, size=(20000, 3)), ["surface"])


def test_mesh_cpu_equals_cuda():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    sphere.visual.vertex_colors = (np.clip(sphere.vertices / 20 + 0.5, 0, 1) * 255).astype(np.uint8)
    design = sampled.mesh(sphere) | wf.box(6).translate((9, 0, 0))
    points = np.random.default_rng(2).uniform(-14, 14, size=(20000, 3))
    both_devices(design, points, ["color_rgba"])
