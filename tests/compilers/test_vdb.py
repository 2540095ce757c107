"""The VDB target: files listed by OpenVDB's own vdb_print (grid names, voxel size, active voxel counts against
the numpy reference evaluator), values read back through wf.volume (.vdb through vdb_tool, .nvdb through Warp),
and a design -> .vdb -> wf.volume -> inkjet round trip against the design's own slices."""

import re
import shutil
import subprocess

import numpy as np
import pytest
from slice_reading import read_stack

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.compilers.vdb.writers import openvdb_python
from wfab.errors import MissingDependencyError

VOXEL, BAND = 0.5, 3.0


def has_openvdb_python() -> bool:
    try:
        openvdb_python()
    except MissingDependencyError:
        return False
    return True


needs_openvdb = pytest.mark.skipif(not has_openvdb_python() or shutil.which("vdb_print") is None
                                   or shutil.which("vdb_tool") is None,
                                   reason="OpenVDB tools or bindings missing (apt libopenvdb-tools python3-openvdb)")


def graded_part():
    soft, rigid = wf.fractions(agilus30=0.9, vero=0.1), wf.fractions(agilus30=0.1, vero=0.9)
    body = wf.box((8.0, 5.0, 3.0)) | wf.sphere(2.2).translate((4.0, 0.0, 0.0))
    return (body.with_attribute("volume_fractions", wf.linear(soft, rigid, (-4, 0, 0), (6, 0, 0)))
            .with_attribute("modulus", 50.0 + 20.0 * wf.X)
            .with_attribute("color_rgba", wf.vec4(0.2, 0.5 + 0.05 * wf.Y, 0.8, 1.0)))


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    out = tmp_path_factory.mktemp("vdb") / "part"
    if not has_openvdb_python():
        pytest.skip("pyopenvdb (python3-openvdb) not installed")
    manifest = wf.compile(graded_part(), "vdb", out, voxel=VOXEL, band=BAND, device="cpu").to_dict()
    return out, manifest


def voxel_centres(manifest):
    shape = manifest["sampling_grid"]["shape_xyz"]
    i, j, k = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    index = np.stack([i, j, k], -1).reshape(-1, 3)
    return index, np.asarray(manifest["translation_mm"]) + index * VOXEL


def vdb_print(path):
    """{grid name: (active voxels, voxel size)} from OpenVDB's vdb_print -l."""
    text = subprocess.run(["vdb_print", "-l", str(path)], capture_output=True, text=True, check=True).stdout
    grids = {}
    for block in text.split("Name: ")[1:]:
        name = block.split("\n", 1)[0].strip()
        active = int(re.search(r"Number of active voxels:\s+([\d,]+)", block).group(1).replace(",", ""))
        grids[name] = (active, float(re.search(r"voxel size: ([\d.]+)", block).group(1)))
    return grids


@needs_openvdb
def test_vdb_print_lists_the_grids_with_their_voxel_size_and_active_voxels(compiled):
    out, manifest = compiled
    listed = vdb_print(out / "fields.vdb")
    expected_names = {"sdf", "modulus", "color_rgba_rgb", "color_rgba_alpha", "volume_fractions_agilus30",
                      "volume_fractions_vero"}
    assert set(listed) == expected_names
    assert all(size == VOXEL for _, size in listed.values())
    _, points = voxel_centres(manifest)
    sdf = evaluate(graded_part(), points, [])[0]
    band, inside = sdf < BAND * VOXEL, sdf <= 0.0
    ties = np.abs(sdf) < 1e-4
    assert abs(listed["sdf"][0] - band.sum()) <= ties.sum()
    for name in expected_names - {"sdf"}:  # defined inside, extended over the same band
        assert abs(listed[name][0] - band.sum()) <= ties.sum(), name
    assert inside.sum() < band.sum()
    assert {g["name"]: g["active_voxels"] for g in manifest["grids"]} == {n: v[0] for n, v in listed.items()}


@needs_openvdb
def test_vdb_tool_lists_the_same_grids_types_and_counts(compiled):
    out, manifest = compiled
    result = subprocess.run(["vdb_tool", "-read", str(out / "fields.vdb"), "-print"], capture_output=True,
                            text=True, check=True)
    text = result.stdout + result.stderr  # vdb_tool prints its listing on stderr
    rows = re.findall(r'name = "(\w+)", type = "(\w+)".*voxels = (\d+), dx = ([\d.]+)', text)
    listed = {name: (kind, int(voxels), float(dx)) for name, kind, voxels, dx in rows}
    expected = {g["name"]: ("vec3s" if g["kind"] == "vec3" else "float", g["active_voxels"], VOXEL)
                for g in manifest["grids"]}
    assert listed == expected


@needs_openvdb
@pytest.mark.parametrize("suffix", ["vdb", "nvdb"])
def test_wf_volume_reproduces_the_values_at_voxel_centres(compiled, suffix):
    out, manifest = compiled
    index, points = voxel_centres(manifest)
    sdf, values, _ = evaluate(graded_part(), points, ["modulus", "volume_fractions", "color_rgba"])
    rng = np.random.default_rng(2)
    chosen = rng.choice(np.flatnonzero(sdf < -0.01), 200, replace=False)
    grids = {"modulus": "modulus", "volume_fractions_vero": "vero_share", "color_rgba_rgb": "colour", "sdf": "sdf_mm"}
    volume = wf.volume(out / f"fields.{suffix}", attribute=grids)
    read = wf.sample(volume, points[chosen], ["modulus", "vero_share", "colour", "sdf_mm"], device="cpu").values
    np.testing.assert_allclose(read["modulus"], values["modulus"][chosen], rtol=1e-6)
    np.testing.assert_allclose(read["vero_share"], values["volume_fractions"][chosen, 1], atol=1e-6)
    np.testing.assert_allclose(read["colour"], values["color_rgba"][chosen, :3], atol=1e-6)
    np.testing.assert_allclose(read["sdf_mm"], sdf[chosen], atol=1e-5)


@needs_openvdb
def test_design_to_vdb_to_inkjet_gives_the_same_slices(compiled, tmp_path):
    out, _ = compiled
    volume = wf.volume(out / "fields.vdb", attribute={"sdf": "sdf_mm", "volume_fractions_agilus30": "soft",
                                                     "volume_fractions_vero": "rigid"})
    body = volume.threshold(0.0, "sdf_mm", inside="below")
    rebuilt = body.with_attribute("volume_fractions", wf.fractions(agilus30=body.field("soft"),
                                                                   vero=body.field("rigid")))
    common = {"coarse": True, "device": "cpu", "seed": 1, "gcvf": False, "min_slices": 0, "keep_empty": False}
    wf.compile(graded_part(), "inkjet", tmp_path / "direct", **common)
    wf.compile(rebuilt, "inkjet", tmp_path / "through", **common)
    direct, direct_labels = read_stack(tmp_path / "direct")
    through, through_labels = read_stack(tmp_path / "through")
    same_place = on_grid_of(direct, through, through_labels, direct_labels.shape)
    inside, again = direct_labels > 0, same_place > 0
    k, j, i = np.indices(inside.shape)
    voxel = np.asarray(direct["grid"]["voxel_mm"])
    centres = np.asarray(direct["grid"]["origin_mm"]) + (np.stack([i, j, k + direct.get("first_layer", 0)], -1)
                                                         + 0.5) * voxel
    sdf = evaluate(graded_part(), centres.reshape(-1, 3), [])[0].reshape(inside.shape)
    clear = np.abs(sdf) > VOXEL  # farther from the surface than the VDB's sampling
    assert np.mean(inside[clear] != again[clear]) < 0.002
    assert abs(int(again.sum()) - int(inside.sum())) < 0.1 * inside.sum()
    shares = []
    for column in range(direct_labels.shape[2]):  # planes across the x gradient (layers all average to 0.5)
        layer, layer_again = direct_labels[:, :, column], same_place[:, :, column]
        printed = (layer > 0).sum()
        if printed > 200:  # each plane's Agilus30 share, within two independent halftones' noise
            share = (layer == 1).sum() / printed
            noise = 3.0 * np.sqrt(2.0 * share * (1.0 - share) / printed)
            again_share = (layer_again == 1).sum() / max((layer_again > 0).sum(), 1)
            assert again_share == pytest.approx(share, abs=0.02 + noise)
            shares.append(share)
    assert max(shares) - min(shares) > 0.5  # the gradient is there to be checked


def on_grid_of(target: dict, source: dict, labels: np.ndarray, shape) -> np.ndarray:
    """``labels`` of the ``source`` compile at the voxel centres of the ``target`` compile's grid (nearest)."""
    voxel = np.asarray(target["grid"]["voxel_mm"])
    assert np.allclose(voxel, source["grid"]["voxel_mm"])
    first_layer = lambda m: np.asarray(m["grid"]["origin_mm"]) + np.array([0, 0, m.get("first_layer", 0)]) * voxel  # noqa: E731
    shift = np.rint((first_layer(target) - first_layer(source)) / voxel).astype(int)
    out = np.zeros(shape, labels.dtype)
    k, j, i = np.indices(shape)
    sk, sj, si = k + shift[2], j + shift[1], i + shift[0]
    valid = (sk >= 0) & (sk < labels.shape[0]) & (sj >= 0) & (sj < labels.shape[1]) & (si >= 0) & \
        (si < labels.shape[2])
    out[valid] = labels[sk[valid], sj[valid], si[valid]]
    return out


def test_unknown_format_is_refused(tmp_path):
    with pytest.raises(wf.PlanError, match="unknown formats"):
        wf.compile(wf.sphere(2.0), "vdb", tmp_path / "x", formats="obj", device="cpu")
