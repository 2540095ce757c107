"""Translated designs give identical results on CUDA and on the CPU device."""

from __future__ import annotations

import numpy as np
import pytest

import wfab as wf
from wfab.translation.resolver import resolve

pytestmark = pytest.mark.gpu


def _cuda_or_skip() -> None:
    import warp as wp

    wp.init()
    if not wp.is_cuda_available():
        pytest.skip("no CUDA device")


@pytest.mark.parametrize(("required", "workflow"), [({"volume_fractions"}, "j750"),
                                                    ({"temperature", "flow_rate"}, "foaming-tpu")])
def test_bar_translation_cpu_equals_cuda(required, workflow):
    _cuda_or_skip()
    bar = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(60, 95, (-38, 0, 0), (38, 0, 0)))
    design = resolve(bar, required, workflow)
    points = np.random.default_rng(1).uniform([-55, -17, -6], [55, 17, 6], (20000, 3)).astype(np.float32)
    cpu, gpu = (wf.sample(design, points, sorted(required), device=d) for d in ("cpu", "cuda:0"))
    for name in required:
        assert (cpu.defined[name] == gpu.defined[name]).all()
        np.testing.assert_allclose(cpu.values[name], gpu.values[name], atol=2e-6)


def test_modulus_toughness_table_cpu_equals_cuda():
    _cuda_or_skip()
    body = wf.box(10000.0).with_attribute("modulus", wf.X).with_attribute("toughness", wf.Y)
    design = resolve(body, {"volume_fractions"}, "j750")
    rng = np.random.default_rng(2)
    points = np.stack([10 ** rng.uniform(-1, 3.5, 20000), rng.uniform(0, 6.5, 20000), np.zeros(20000)], -1)
    cpu, gpu = (wf.sample(design, points.astype(np.float32), ["volume_fractions"], device=d) for d in ("cpu", "cuda:0"))
    assert (cpu.defined["volume_fractions"] == gpu.defined["volume_fractions"]).mean() > 0.999
    both = cpu.defined["volume_fractions"] & gpu.defined["volume_fractions"]
    np.testing.assert_allclose(cpu.values["volume_fractions"][both], gpu.values["volume_fractions"][both], atol=1e-5)
