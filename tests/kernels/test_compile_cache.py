"""First-run compiles: Warp's precompiled header kept in the kernel cache, and only launched kernels compiled.

Each case runs fresh processes over empty Warp and wfab caches (as a first run on a new machine) and
reads the outcome from the cache folders: which kernel modules were compiled, and whether the header was
made once and reused.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

import wfab as wf
from wfab.analysis.reference import evaluate

SCRIPT = textwrap.dedent("""
    import hashlib, json, sys
    import numpy as np
    import wfab as wf

    designs = {
        "sphere": wf.sphere(3.0),
        "bar": wf.box((6.0, 3.0, 2.0)).with_attribute("shore_hardness", wf.linear(60, 80, (-3, 0, 0), (3, 0, 0))),
        "torus": wf.torus(3.0, 1.0),
    }
    out = {}
    for name in sys.argv[1].split(","):
        design = designs[name]
        grid = wf.Grid.covering(design, 0.5)
        sdf = np.concatenate([s.sdf for s in wf.sample_grid(design, grid, device="cpu")])
        out[name] = {"sha": hashlib.sha256(sdf.tobytes()).hexdigest(), "sdf": sdf.ravel()[::97].tolist()}
    if len(sys.argv) > 2:  # a probe: the point kernel
        out["probe"] = float(wf.sample(designs["sphere"], [[0.0, 0.0, 0.0]], device="cpu").sdf[0])
    print(json.dumps(out))
""")


def run(tmp_path: Path, names: str, probe: bool = False, **env) -> dict:
    environ = {k: v for k, v in os.environ.items() if k != "WFAB_WARP_PCH"}
    environ.update(WARP_CACHE_PATH=str(tmp_path / "warp"), WFAB_CACHE_DIR=str(tmp_path / "wfab"), **env)
    done = subprocess.run([sys.executable, "-c", SCRIPT, names, *(["probe"] if probe else [])], env=environ,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def kernel_folders(tmp_path: Path) -> list[str]:
    return sorted(p.name for p in (tmp_path / "warp").glob("*/wp_*") if p.is_dir())


def headers(tmp_path: Path) -> list[Path]:
    return sorted((tmp_path / "warp").glob("*/wfab_pch_*/*.pch"))


def test_header_is_built_once_and_reused_and_a_bad_one_is_replaced(tmp_path):
    first = run(tmp_path, "sphere", probe=True)
    made = headers(tmp_path)
    assert len(made) == 1, "the first compile leaves its precompiled header in the kernel cache"
    stamp = made[0].stat()
    folders = kernel_folders(tmp_path)
    # a CPU grid compiles the flat voxel kernel, a probe the point kernel; never rows or the CUDA grid kernel
    assert sum(f.startswith("wp_sample_voxels") for f in folders) == 1
    assert sum(f.startswith("wp_sample_points") for f in folders) == 1
    assert not [f for f in folders if f.startswith(("wp_sample_rows", "wp_sample_grid", "wp_wfab_gen"))]

    second = run(tmp_path, "bar,sphere")  # a new kernel (bar) compiles against the kept header
    assert len(kernel_folders(tmp_path)) == len(folders) + 1
    again = headers(tmp_path)[0].stat()
    assert (again.st_ino, again.st_mtime_ns, again.st_size) == (stamp.st_ino, stamp.st_mtime_ns, stamp.st_size)
    assert second["sphere"] == first["sphere"]

    made[0].write_bytes(b"not a precompiled header")  # a header that does not fit: Warp compiles without it
    third = run(tmp_path, "torus")
    assert not [p for p in headers(tmp_path) if p.read_bytes() == b"not a precompiled header"]
    torus = wf.torus(3.0, 1.0)
    grid = wf.Grid.covering(torus, 0.5)
    zz, yy, xx = np.meshgrid(grid.centres(2), grid.centres(1), grid.centres(0), indexing="ij")
    points = np.stack([xx, yy, zz], axis=-1).reshape(-1, 3)[::97]
    np.testing.assert_allclose(third["torus"]["sdf"], evaluate(torus, points)[0], atol=1e-4)

    own = run(tmp_path / "temp", "bar,sphere,torus", WFAB_WARP_PCH="temp")  # Warp's own temporary headers
    assert not headers(tmp_path / "temp")
    assert {k: v["sha"] for k, v in own.items()} == {
        "bar": second["bar"]["sha"], "sphere": first["sphere"]["sha"], "torus": third["torus"]["sha"]}
