"""Pinned content hashes of small inkjet stacks: refactors of the pipeline must not change a byte.

Each case compiles a small design on the CPU and hashes every slice's decoded RGBA pixels (in order; the
PNG bytes also depend on the deflate library installed) plus the per-material voxel counts. The hashes
were recorded before the compile pipeline moved out of the inkjet package; a change here means the
output changed and needs a reason.

The two colour cases ("colour", "volume") were re-pinned when the colour table was rebuilt from material
appearance (Kubelka-Munk) instead of the slice keys: compiled with the previous table as a user
``color_table`` they still give their previous hashes (53e8e420..., 74b65cbb...), with the same inside voxel
counts, so the table is the only change. The geometry-only cases are unchanged.
"""

import hashlib
import runpy
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import wfab as wf
from wfab.design_files import load_design

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PITCH = (25.4 / 600, 25.4 / 300, 0.027)
VOXEL = (PITCH[0] * 4, PITCH[1] * 2, PITCH[2] * 4)


def graded_bar():
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.3, vero=0.7)
    return wf.box((8.0, 3.0, 1.0)).with_attribute("volume_fractions", wf.linear(soft, rigid, (-4, 0, 0), (4, 0, 0)))


def colour_ball():
    return wf.sphere(2.5).with_attribute("color_rgba", wf.vec4(0.5 + 0.1 * wf.X, 0.3, 0.8 - 0.1 * wf.X, 1.0))


def example(name: str):
    path = EXAMPLES / name
    return load_design(path), runpy.run_path(str(path)).get("workflow")


CASES = {
    "stochastic": (graded_bar, {"dither": "stochastic", "voxel": VOXEL}),
    "error-diffusion": (graded_bar, {"dither": "error-diffusion", "voxel": VOXEL}),
    "blue-noise": (graded_bar, {"dither": "blue-noise", "voxel": VOXEL}),
    "colour": (colour_ball, {"voxel": VOXEL}),
    "mesh": (lambda: example("22_mesh_graded.py"), {"coarse": True}),
    "volume": (lambda: example("20_ct_color.py"), {"coarse": True}),
}

PINNED = {
    "blue-noise": "01212d40a0967555514a498a45d7daf4092ea1474a717451ea127832fc59ebfb",
    "colour": "fa9e32a75fd411b0a2d5ae60783aa1d0feb0a76311ac1d8a4a1d7be70ed0f257",
    "error-diffusion": "b16b2e8d497ffa2b6efe6574e7ebe9d5f976d27d04c1464ed5de2700df531168",
    "mesh": "d04e9659fb34270978c6051342389c0b96609d2c27a261de13116b2be4a5dda8",
    "stochastic": "f3e0fb82c0bc08ebe7f8993fa0db9d837ce3ca59561b39d508c402a087f94115",
    "volume": "5bfeb3ff54969966bf5f9cfbaf50733d88ec11676a9b7fc34c75d16bde3a3a52",
}


def stack_hash(out: Path, manifest) -> str:
    digest = hashlib.sha256()
    for name in sorted(f for f in manifest.files if f.endswith(".png")):
        with Image.open(out / name) as image:
            digest.update(np.asarray(image.convert("RGBA")).tobytes())
    for material in manifest.data["materials"]:
        digest.update(f"{material['name']}={material['voxels']};".encode())
    return digest.hexdigest()


@pytest.mark.parametrize("case", sorted(CASES))
def test_stack_bytes_are_pinned(case, tmp_path):
    make, options = CASES[case]
    made = make()
    design, workflow = made if isinstance(made, tuple) else (made, None)
    out = tmp_path / case
    manifest = wf.compile(design, "inkjet", out, device="cpu", seed=11, gcvf=False, workflow=workflow, **options)
    assert manifest.data["voxels"]["inside"] > 0
    assert stack_hash(out, manifest) == PINNED[case]
