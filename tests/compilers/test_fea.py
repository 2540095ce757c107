"""The FE target: decks solved by CalculiX (ccx) against the analytic elongation of graded bars, files read back
with meshio, element properties against the numpy reference evaluator at element centres, and realised
properties against the raster target's halftone bitmaps counted per element."""

import re
import shutil

import meshio
import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.errors import PlanError, ResolutionError
from wfab.translation.calibration.mechanics import homogenise

LENGTH, SIDE, FORCE = 60.0, 10.0, 100.0
needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX ccx not installed (apt calculix-ccx)")


def graded_bar(attribute: str, low: float, high: float):
    field = wf.linear(low, high, start=(-LENGTH / 2, 0, 0), end=(LENGTH / 2, 0, 0))
    return wf.box((LENGTH, SIDE, SIDE)).with_attribute(attribute, field)


def solve_bar(tmp_path, design, name, **options):
    return wf.compile(design, "fea", tmp_path / name, element_size=2.0, fixed="xmin", loaded="xmax",
                      load=(FORCE, 0.0, 0.0), solve=True, device="cpu", **options).to_dict()


def meshed_span(out):
    points = meshio.read(out / "model.vtu").points
    lo, hi = points.min(axis=0), points.max(axis=0)
    return lo, hi, (hi[1] - lo[1]) * (hi[2] - lo[2])


def analytic_elongation(modulus_of_x, lo, hi, area):
    """∫ F / (A E(x)) dx over the meshed bar, by a fine trapezoid rule."""
    x = np.linspace(lo[0], hi[0], 20001)
    return np.trapezoid(FORCE / (area * modulus_of_x(x)), x)


def linear_in_x(low, high):
    return lambda x: low + (high - low) * np.clip((x + LENGTH / 2) / LENGTH, 0.0, 1.0)


@needs_ccx
@pytest.mark.parametrize("element_type", ["C3D8", "C3D8I"])
def test_uniform_bar_matches_the_analytic_elongation_exactly(tmp_path, element_type):
    manifest = solve_bar(tmp_path, wf.box((LENGTH, SIDE, SIDE)).with_attribute("modulus", 200.0), element_type,
                         element_type=element_type)
    lo, hi, area = meshed_span(tmp_path / element_type)
    computed = manifest["solution"]["loaded_face_mean_displacement_mm"][0]
    assert computed == pytest.approx(FORCE * (hi[0] - lo[0]) / (area * 200.0), rel=1e-5)


@needs_ccx
def test_bar_graded_in_modulus_matches_the_integral(tmp_path):
    manifest = solve_bar(tmp_path, graded_bar("modulus", 100.0, 300.0), "graded", materials="per-element")
    lo, hi, area = meshed_span(tmp_path / "graded")
    computed = manifest["solution"]["loaded_face_mean_displacement_mm"][0]
    assert computed == pytest.approx(analytic_elongation(linear_in_x(100.0, 300.0), lo, hi, area), rel=0.02)
    nominal = FORCE / SIDE**2 * LENGTH / 200.0 * np.log(3.0)  # the design's 60 x 10 x 10 bar
    assert computed == pytest.approx(nominal, rel=0.05)


@needs_ccx
def test_bar_graded_in_shore_goes_through_gent_and_matches_the_integral(tmp_path):
    manifest = solve_bar(tmp_path, graded_bar("shore_hardness", 40.0, 80.0), "shore", materials="bins", bins=64)
    assert "shore_a_modulus_gent" in manifest["sources"]["modulus"]
    gent = lambda s: 0.0981 * (56 + 7.62336 * s) / (0.137505 * (254 - 2.54 * s))  # noqa: E731
    lo, hi, area = meshed_span(tmp_path / "shore")
    expected = analytic_elongation(lambda x: gent(linear_in_x(40.0, 80.0)(x)), lo, hi, area)
    assert manifest["solution"]["loaded_face_mean_displacement_mm"][0] == pytest.approx(expected, rel=0.03)


def inp_materials(path):
    """{element set: (E, nu)} and {element id: set} parsed from the deck's text."""
    text = path.read_text()
    elastic = {m.group(1): (float(m.group(2)), float(m.group(3))) for m in re.finditer(
        r"\*MATERIAL, NAME=(\w+)\n\*ELASTIC\n([^,\n]+), ([^\n]+)", text)}
    sections = dict(re.findall(r"\*SOLID SECTION, ELSET=(\w+), MATERIAL=(\w+)", text))
    return elastic, sections


def test_files_reread_and_fields_equal_the_design_at_element_centres(tmp_path):
    design = graded_bar("shore_hardness", 40.0, 80.0).with_attribute("poisson_ratio", wf.linear(
        0.3, 0.45, start=(0, -5, 0), end=(0, 5, 0)))
    manifest = wf.compile(design, "fea", tmp_path / "m", element_size=3.0, materials="per-element",
                          device="cpu").to_dict()
    deck = meshio.read(tmp_path / "m" / "model.inp")
    cells = deck.cells_dict["hexahedron"]
    assert len(cells) == manifest["elements"] and len(deck.points) == manifest["nodes"]
    assert {"NXMIN", "NXMAX", "NZMAX"} <= set(deck.point_sets)
    centres = deck.points[cells].mean(axis=1)
    sdf, values, _ = evaluate(design, centres, ["shore_hardness", "poisson_ratio"])
    assert np.all(sdf < 0)
    gent = 0.0981 * (56 + 7.62336 * values["shore_hardness"]) / (0.137505 * (254 - 2.54 * values["shore_hardness"]))
    elastic, sections = inp_materials(tmp_path / "m" / "model.inp")
    element_set = {int(e): name for name, members in deck.cell_sets.items() for e in members[0]}
    from_deck = np.array([elastic[sections[element_set[e]]] for e in range(len(cells))])
    np.testing.assert_allclose(from_deck[:, 0], gent, rtol=1e-5)
    np.testing.assert_allclose(from_deck[:, 1], values["poisson_ratio"], atol=1e-5)
    for name in ("model.vtu", "model.xdmf"):
        cell_data = meshio.read(tmp_path / "m" / name).cell_data
        np.testing.assert_allclose(cell_data["modulus"][0], gent, rtol=1e-5)
        np.testing.assert_allclose(cell_data["density"][0], 1.17)
    assert manifest["sources"]["density"].startswith("option default")


def test_binned_materials_stay_within_their_bin(tmp_path):
    manifest = wf.compile(graded_bar("modulus", 10.0, 1000.0), "fea", tmp_path / "b", element_size=3.0, bins=8,
                          formats="inp,vtu", device="cpu").to_dict()
    assert 4 <= manifest["materials"] <= 8 and not (tmp_path / "b" / "model.xdmf").exists()
    elastic, _ = inp_materials(tmp_path / "b" / "model.inp")
    modulus = meshio.read(tmp_path / "b" / "model.vtu").cell_data["modulus"][0]
    material = meshio.read(tmp_path / "b" / "model.vtu").cell_data["material"][0]
    binned = np.array([elastic[f"M{m}"][0] for m in material])
    assert np.max(np.abs(np.log(binned / modulus))) <= np.log(modulus.max() / modulus.min()) / 8


PITCH = (25.4 / 600, 25.4 / 300, 0.027)
VOXEL = (PITCH[0] * 4, PITCH[1] * 2, PITCH[2] * 2)


def fraction_bar():
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.1, vero=0.9)
    return wf.box((8.0, 2.0, 1.0)).with_attribute("volume_fractions", wf.linear(soft, rigid, (-4, 0, 0), (4, 0, 0)))


def read_bitmaps(folder):
    """[z, y, x] bool stack of one material's 1-bit raster layers (rows flipped back to +y)."""
    import OpenImageIO as oiio

    layers = []
    for path in sorted(folder.iterdir()):
        image = oiio.ImageInput.open(str(path))
        layers.append(np.asarray(image.read_image(image.spec().format))[..., 0][::-1] > 0)
        image.close()
    return np.stack(layers)


def test_realised_properties_count_the_raster_halftone_per_element(tmp_path):
    common = {"voxel": VOXEL, "device": "cpu", "seed": 3, "dither": "blue-noise"}
    manifest = wf.compile(fraction_bar(), "fea", tmp_path / "f", element_size=1.0, properties="realised",
                          **common).to_dict()
    raster = wf.compile(fraction_bar(), "raster", tmp_path / "r", **common).to_dict()
    cx, cy, cz = manifest["element_grid"]["voxels_per_element"]
    mesh = meshio.read(tmp_path / "f" / "model.vtu")
    origin, edge = np.array(manifest["element_grid"]["origin_mm"]), np.array(manifest["element_grid"]["element_mm"])
    index = np.floor((mesh.points[mesh.cells_dict["hexahedron"]].mean(axis=1) - origin) / edge).astype(int)
    fractions = {}
    for material, entry in zip(("agilus30", "vero"), raster["materials"], strict=True):  # label order
        stack = read_bitmaps(tmp_path / "r" / entry["folder"])
        counts = np.array([stack[k * cz:(k + 1) * cz, j * cy:(j + 1) * cy, i * cx:(i + 1) * cx].sum()
                           for i, j, k in index])
        fractions[material] = counts
    filled = fractions["agilus30"] + fractions["vero"]
    realised_soft = mesh.cell_data["fraction_agilus30_realised"][0]
    np.testing.assert_allclose(realised_soft, fractions["agilus30"] / filled, atol=1e-12)
    expected = homogenise(np.stack([fractions["agilus30"], fractions["vero"]], -1) / filled[:, None],
                          ["agilus30", "vero"], "calibrated")
    np.testing.assert_allclose(mesh.cell_data["modulus"][0], expected["modulus"], rtol=1e-9)
    requested = mesh.cell_data["modulus_requested"][0]
    assert np.median(np.abs(np.log(mesh.cell_data["modulus"][0] / requested))) < 0.25  # halftone noise per element
    assert manifest["sources"]["modulus"].startswith("realised allocation")


def test_a_load_case_needs_all_three_parts(tmp_path):
    with pytest.raises(PlanError, match="--fixed, --loaded and --load"):
        wf.compile(graded_bar("modulus", 1.0, 2.0), "fea", tmp_path / "x", fixed="xmin", device="cpu")


def test_no_mechanical_intent_names_the_missing_modulus(tmp_path):
    with pytest.raises(ResolutionError, match="modulus"):
        wf.compile(wf.box(5.0).with_attribute("temperature", 200.0), "fea", tmp_path / "y", device="cpu")


@needs_ccx
def test_boundary_conforming_mesh_brings_a_round_bar_closer_to_the_analytic_elongation(tmp_path):
    rod = wf.cylinder(4.0, LENGTH).rotate(90, (0, 1, 0)).with_attribute("modulus", 200.0)
    exact = FORCE * LENGTH / (np.pi * 4.0**2 * 200.0)
    errors = {}
    for conform in (False, True):
        manifest = wf.compile(rod, "fea", tmp_path / str(conform), element_size=1.0, fixed="xmin", loaded="xmax",
                              load=(FORCE, 0.0, 0.0), solve=True, conform=conform, device="cpu").to_dict()
        errors[conform] = abs(manifest["solution"]["loaded_face_mean_displacement_mm"][0] / exact - 1.0)
    off_surface = {}
    for conform in (False, True):
        points = meshio.read(tmp_path / str(conform) / "model.vtu").points
        radius = np.hypot(points[:, 1], points[:, 2])
        off_surface[conform] = np.abs(radius[radius > 3.2] - 4.0).mean()  # the outer nodes' distance to the surface
    assert off_surface[True] < 0.6 * off_surface[False]
    assert errors[True] < errors[False] and errors[True] < 0.03


def test_cli_compiles_a_design_file_to_fea(tmp_path):
    import subprocess
    import sys

    design = tmp_path / "bar.py"
    design.write_text("import wfab as wf\ndesign = wf.box((20, 4, 4)).with_attribute('shore_hardness', 60.0)\n")
    result = subprocess.run([sys.executable, "-m", "wfab", "compile", str(design), "--target", "fea", "-o",
                             str(tmp_path / "out"), "--element-size", "2", "--formats", "inp", "--device", "cpu"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "C3D8I elements" in result.stdout
    assert len(meshio.read(tmp_path / "out" / "model.inp").cells_dict["hexahedron"]) == 10 * 2 * 2
