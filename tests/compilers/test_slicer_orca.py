"""OrcaSlicer projects checked structurally against OrcaSlicer's project layout (production-extension
components, model_settings.config parts and plate, JSON project settings), read back with the standard
library's zip, XML and JSON readers, and the meshes with trimesh's own 3MF reader."""

import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh

import wfab as wf

CORE = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"
PRODUCTION_PATH = "{http://schemas.microsoft.com/3dmanufacturing/production/2015/06}path"
RELS = "{http://schemas.openxmlformats.org/package/2006/relationships}"
BAR = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65, 85, (-38, 0, 0), (38, 0, 0)))


@pytest.fixture(scope="module")
def tpu_project(tmp_path_factory):
    out = tmp_path_factory.mktemp("orca") / "bar.3mf"
    manifest = wf.compile(BAR, "orcaslicer", out, workflow="foaming-tpu", regions=3, voxel=1.0, device="cpu")
    return out, manifest


def test_orca_layout_has_components_parts_plate_and_settings(tpu_project):
    out, manifest = tpu_project
    with zipfile.ZipFile(out) as archive:
        names = set(archive.namelist())
        model = ET.fromstring(archive.read("3D/3dmodel.model"))
        rels = ET.fromstring(archive.read("3D/_rels/3dmodel.model.rels"))
        settings = ET.fromstring(archive.read("Metadata/model_settings.config"))
        parts_model = ET.fromstring(archive.read("3D/Objects/object_1.model"))
    assert {"[Content_Types].xml", "_rels/.rels", "Metadata/project_settings.config"} <= names
    metadata = {m.get("name"): m.text for m in model.iter(f"{CORE}metadata")}
    assert metadata["Application"].startswith("OrcaSlicer-") and metadata["BambuStudio:3mfVersion"] == "1"
    assert model.get("requiredextensions") == "p"
    (assembly,) = [o for o in model.iter(f"{CORE}object") if o.find(f"{CORE}components") is not None]
    components = list(assembly.iter(f"{CORE}component"))
    paths = {c.get(PRODUCTION_PATH) for c in components}
    assert paths == {"/3D/Objects/object_1.model"}
    assert {r.get("Target") for r in rels.iter(f"{RELS}Relationship")} == paths
    part_ids = {o.get("id") for o in parts_model.iter(f"{CORE}object")}
    assert {c.get("objectid") for c in components} == part_ids and len(part_ids) == 3
    (item,) = model.iter(f"{CORE}item")
    assert item.get("objectid") == assembly.get("id")
    (config_object,) = settings.iter("object")
    assert config_object.get("id") == assembly.get("id")
    parts = config_object.findall("part")
    assert {p.get("id") for p in parts} == part_ids and {p.get("subtype") for p in parts} == {"normal_part"}
    extruders = [{m.get("key"): m.get("value") for m in p.findall("metadata")}["extruder"] for p in parts]
    assert extruders == ["1", "2", "3"]
    instance = {m.get("key"): m.get("value") for m in settings.find("plate").find("model_instance")}
    assert instance["object_id"] == assembly.get("id") and instance["instance_id"] == "0"
    assert settings.find("assemble").find("assemble_item").get("object_id") == assembly.get("id")


def test_orca_settings_are_virtual_extruders_with_temperature_and_flow(tpu_project):
    out, manifest = tpu_project
    with zipfile.ZipFile(out) as archive:
        settings = json.loads(archive.read("Metadata/project_settings.config"))
    regions = manifest.data["regions"]
    assert settings["nozzle_temperature"] == [f"{r['value']:g}" for r in regions]
    assert settings["nozzle_temperature_initial_layer"] == settings["nozzle_temperature"]
    assert settings["filament_flow_ratio"] == ["1"] * 3 and len(settings["filament_colour"]) == 3
    assert settings["single_extruder_multi_material"] == "1" and settings["manual_filament_change"] == "1"
    gcode = settings["change_filament_gcode"]
    assert "M104 S{nozzle_temperature[next_extruder]}" in gcode
    for number, region in enumerate(regions):
        assert f"next_extruder=={number}}}M221 S{round(100 * region['flow'])}" in gcode
    assert all(isinstance(v, str) for k, v in settings.items() if not isinstance(v, list))


def test_orca_meshes_read_by_trimesh_close_and_sit_on_the_plate(tpu_project):
    out, manifest = tpu_project
    scene = trimesh.load(out)
    assert len(scene.geometry) == 3
    assert all(mesh.is_watertight and mesh.is_winding_consistent for mesh in scene.geometry.values())
    whole = scene.to_geometry()
    assert whole.volume == pytest.approx(100 * 30 * 10, rel=0.01)
    assert np.allclose(whole.bounds, [[75, 90, 0], [175, 120, 10]], atol=1e-3)  # centred on the 250 x 210 bed


def test_orca_per_part_infill_keys(tmp_path):
    design = wf.box((40, 20, 6)).with_attribute("infill_density", wf.linear(15, 45, (-20, 0, 0), (20, 0, 0)))
    out = tmp_path / "infill.3mf"
    wf.compile(design, "orcaslicer", out, regions=2, voxel=1.0, device="cpu")
    settings = ET.fromstring(zipfile.ZipFile(out).read("Metadata/model_settings.config"))
    values = [{m.get("key"): m.get("value") for m in p.findall("metadata")} for p in settings.iter("part")]
    densities = [float(v["sparse_infill_density"].rstrip("%")) for v in values]
    x = np.arange(-19.5, 20)
    density = 15 + 30 * (x + 20) / 40
    assert densities == pytest.approx([density[density < 30].mean(), density[density >= 30].mean()], abs=0.01)
    assert all(v["extruder"] == "1" for v in values)


COLOUR = wf.box((24, 16, 3)).with_attribute("color_rgb", wf.vec3(wf.clamp((wf.X + 12) / 24, 0, 1), 0.3, 0.6))
BLOB = wf.union(wf.sphere(9), wf.box((30, 6, 6)).translate((10, 0, 0)), k=2).with_attribute("infill_density",
                                                                                          20 + wf.X)


@pytest.mark.parametrize(("target", "design"), [("orcaslicer", COLOUR), ("prusaslicer", BLOB)])
def test_projects_are_byte_identical_for_the_same_design(tmp_path, target, design):
    first, second = tmp_path / "a.3mf", tmp_path / "b.3mf"
    for out in (first, second):
        wf.compile(design, target, out, voxel=2.0, device="cpu", dither="stochastic", seed=3)
    assert first.read_bytes() == second.read_bytes()
