"""The raster target: per-material greyscale layers read back with OpenImageIO and checked against the
inkjet labels (same seed and dither) and against the requested fractions (contone)."""

import json
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest
from slice_reading import read_stack

import wfab as wf
from wfab.errors import PlanError

PITCH = (25.4 / 600, 25.4 / 300, 0.027)
VOXEL = (PITCH[0] * 4, PITCH[1] * 2, PITCH[2] * 2)


def gradient_bar():
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.2, vero=0.8)
    return wf.box((6.0, 2.0, 0.6)).with_attribute("volume_fractions", wf.linear(soft, rigid, (-3, 0, 0), (3, 0, 0)))


def read_layers(out, manifest, material: str):
    """[z, y, x] stack of one material's images (rows flipped back to +y), plus the first image's spec."""
    folder = out / next(m["folder"] for m in manifest["materials"] if m["name"] == material)
    stack, spec = [], None
    for path in sorted(folder.iterdir()):
        image = oiio.ImageInput.open(str(path))
        assert image is not None, oiio.geterror()
        spec = spec or image.spec()
        pixels = image.read_image(spec.format)
        image.close()
        stack.append(np.asarray(pixels)[..., 0][::-1])
    return np.stack(stack), spec


def compile_raster(tmp_path, name, **options):
    manifest = wf.compile(gradient_bar(), "raster", tmp_path / name, voxel=VOXEL, device="cpu", seed=5, **options)
    return tmp_path / name, json.loads((tmp_path / name / "manifest.json").read_text()), manifest


@pytest.mark.parametrize("dither", ["stochastic", "blue-noise", "error-diffusion"])
def test_halftones_equal_the_inkjet_labels(tmp_path, dither):
    out, manifest, _ = compile_raster(tmp_path, "raster", dither=dither)
    wf.compile(gradient_bar(), "inkjet", tmp_path / "inkjet", voxel=VOXEL, device="cpu", seed=5, dither=dither,
               gcvf=False)
    _, labels = read_stack(tmp_path / "inkjet")
    nz = manifest["grid"]["shape_xyz"][2]
    total = np.zeros_like(labels[:nz], dtype=np.int64)
    for index, material in enumerate(manifest["materials"]):
        bitmap, spec = read_layers(out, manifest, material["name"])
        assert spec.get_int_attribute("oiio:BitsPerSample") == 1 and spec.nchannels == 1
        assert set(np.unique(bitmap)) <= {0, 1, 255}
        np.testing.assert_array_equal(bitmap > 0, labels[:nz] == index + 1)
        assert material["voxels"] == int((bitmap > 0).sum())
        total += bitmap > 0
    assert total.max() == 1 and int(total.sum()) == manifest["voxels"]["inside"]


@pytest.mark.parametrize("depth", [8, 16])
def test_contone_images_carry_the_requested_fractions(tmp_path, depth):
    out, manifest, _ = compile_raster(tmp_path, f"c{depth}", depth=depth, format="png")
    full = (1 << depth) - 1
    vero, spec = read_layers(out, manifest, "VeroPureWhite")
    soft, _ = read_layers(out, manifest, "Agilus30Clear")
    assert spec.format == ("uint16" if depth == 16 else "uint8")
    grid = manifest["grid"]
    x = np.asarray(grid["origin_mm"][0]) + (np.arange(grid["shape_xyz"][0]) + 0.5) * grid["voxel_mm"][0]
    expected = np.clip((x + 3) / 6, 0, 1) * 0.8
    np.testing.assert_allclose(vero.astype(float) / full, np.broadcast_to(expected, vero.shape),
                               atol=1.5 / full + 1e-6)
    np.testing.assert_allclose((vero.astype(int) + soft.astype(int)), full, atol=1)
    assert sum(m["voxels"] for m in manifest["materials"]) == pytest.approx(manifest["voxels"]["inside"], rel=1e-3)


def test_resolution_tags_give_the_voxel_pitch_in_dpi(tmp_path):
    out, manifest, _ = compile_raster(tmp_path, "dpi")
    _, spec = read_layers(out, manifest, "VeroPureWhite")
    assert spec.get_float_attribute("XResolution") == pytest.approx(25.4 / VOXEL[0], rel=1e-4)
    assert spec.get_float_attribute("YResolution") == pytest.approx(25.4 / VOXEL[1], rel=1e-4)
    assert spec.get_string_attribute("ResolutionUnit").lower() in ("in", "inch")
    assert manifest["target"] == "raster" and manifest["depth"] == 1 and "fidelity" in manifest


def test_bad_depth_and_format_are_plan_errors(tmp_path):
    with pytest.raises(PlanError, match="depth"):
        wf.compile(gradient_bar(), "raster", tmp_path / "a", coarse=True, depth=4)
    with pytest.raises(PlanError, match="format"):
        wf.compile(gradient_bar(), "raster", tmp_path / "b", coarse=True, format="bmp")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_cli_raster_target(tmp_path):
    design = tmp_path / "bar.py"
    design.write_text("import wfab as wf\ndesign = wf.box((4, 2, 0.5)).with_attribute("
                      "'volume_fractions', wf.fractions(vero=0.5, agilus30=0.5))\n")
    result = subprocess.run([sys.executable, "-m", "wfab", "compile", str(design), "--target", "raster", "-o",
                             str(tmp_path / "out"), "--coarse", "--depth", "8", "--format", "tiff"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["depth"] == 8 and all(f.endswith((".tif", ".json")) for f in manifest["files"])
    bad = subprocess.run([sys.executable, "-m", "wfab", "compile", str(design), "--target", "raster", "-o",
                          str(tmp_path / "bad"), "--coarse", "--depth", "3"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 1 and "depth" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_raster_refuses_a_gcvf_request(tmp_path):
    with pytest.raises(PlanError, match="gcvf"):
        wf.compile(gradient_bar(), "raster", tmp_path / "g", coarse=True, gcvf=True)
    assert not (tmp_path / "g").exists()
