"""OrcaSlicer (BambuStudio family) project layout.

OrcaSlicer writes projects with the 3MF production extension, and wfab follows that layout:

- ``3D/3dmodel.model``: the assembly object (id ``N + 1``) whose ``<components>`` reference the region
  parts, objects ``1..N`` of ``3D/Objects/object_1.model`` (listed in ``3D/_rels/3dmodel.model.rels``),
  placed on the plate by the build item's transform;
- ``Metadata/model_settings.config``: ``<object id>`` with ``<part id subtype="normal_part">`` per region
  and ``<metadata key=... value=...>`` per-part settings under Orca's names (``extruder``,
  ``sparse_infill_density``, ``wall_loops``, ``top_shell_layers``, ``bottom_shell_layers``), then the
  ``<plate>`` holding the instance and the ``<assemble>`` item;
- ``Metadata/project_settings.config``: the whole configuration as JSON (strings; per-extruder lists).
  Virtual extruders (temperature regions) use single-extruder multi-material with manual filament change
  (no ``Tn`` emitted) and a change-filament G-code that sets ``M104`` and ``M221``.

Orca loads a project's settings only when the model's ``Application`` metadata names its own family
(``OrcaSlicer-<version>``), so that is what it says; ``wfab:Generator`` names the real producer.
"""

from __future__ import annotations

import json
from importlib import resources
from xml.sax.saxutils import quoteattr

from wfab.compilers.slicer.project import Project, toolchange_flow_gcode
from wfab.compilers.slicer.prusa import region_name
from wfab.compilers.slicer.threemf import (
    CONTENT_TYPES,
    MODEL_TYPE,
    RELS,
    Member,
    build_item,
    mesh_object_xml,
    model_document,
    translation,
)

BAMBU_NS = "http://schemas.bambulab.com/package/2021"
PRODUCTION_NS = "http://schemas.microsoft.com/3dmanufacturing/production/2015/06"
OBJECTS_PATH = "3D/Objects/object_1.model"
WFAB_NS = "urn:wfab:3mf:2026"
APPLICATION = "OrcaSlicer-2.2.0"
PART_KEYS = {"fill_density": "sparse_infill_density", "perimeters": "wall_loops",
             "top_solid_layers": "top_shell_layers", "bottom_solid_layers": "bottom_shell_layers",
             "extruder": "extruder"}
EXTRUDER_KEYS = {"temperature": "nozzle_temperature", "first_layer_temperature": "nozzle_temperature_initial_layer",
                 "extrusion_multiplier": "filament_flow_ratio", "filament_colour": "filament_colour",
                 "extruder_colour": "extruder_colour"}


def orca_members(project: Project, extra: list[Member]) -> list[Member]:
    """The package members of an OrcaSlicer project."""
    assembly = len(project.meshes) + 1
    return [("[Content_Types].xml", CONTENT_TYPES), ("_rels/.rels", RELS),
            ("3D/3dmodel.model", assembly_xml(project, assembly)),
            ("3D/_rels/3dmodel.model.rels", _model_rels()),
            (OBJECTS_PATH, parts_xml(project)),
            ("Metadata/model_settings.config", model_settings(project, assembly)),
            ("Metadata/project_settings.config", project_settings(project)), *extra]


def parts_xml(project: Project) -> str:
    """``3D/Objects/object_1.model``: one mesh object per region part (ids ``1..N``)."""
    objects = "".join(mesh_object_xml(number, mesh.vertices, mesh.faces)
                      for number, mesh in enumerate(project.meshes, 1))
    return model_document(objects, "", {"BambuStudio:3mfVersion": "1"}, {"BambuStudio": BAMBU_NS})


def assembly_xml(project: Project, assembly: int) -> str:
    """``3D/3dmodel.model``: the assembly object of components, and its build item."""
    components = "".join(f'    <component p:path="/{OBJECTS_PATH}" objectid="{number}" '
                         f'transform="1 0 0 0 1 0 0 0 1 0 0 0"/>\n' for number in range(1, assembly))
    assembly_object = (f'  <object id="{assembly}" type="model">\n   <components>\n{components}'
                       "   </components>\n  </object>\n")
    metadata = {"Application": APPLICATION, "BambuStudio:3mfVersion": "1", "wfab:Generator": "wfab",
                "Title": project.name}
    namespaces = {"BambuStudio": BAMBU_NS, "p": PRODUCTION_NS, "wfab": WFAB_NS}
    return model_document(assembly_object, build_item(assembly, translation(project.placement)), metadata,
                          namespaces, required_extensions="p")


def _model_rels() -> str:
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<Relationships '
            'xmlns="http://schemas.openxmlformats.org/package/2006/relationships">\n'
            f' <Relationship Target="/{OBJECTS_PATH}" Id="rel-1" Type="{MODEL_TYPE}"/>\n</Relationships>\n')


def model_settings(project: Project, assembly: int) -> str:
    """``Metadata/model_settings.config``: object, parts with per-part settings, plate and assembly."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<config>", f'  <object id="{assembly}">',
             _meta("name", project.name, 4), _meta("extruder", "1", 4)]
    for number, region in enumerate(project.regions, 1):
        settings = {"name": region_name(project, region), "matrix": "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"}
        settings.update({PART_KEYS[k]: v for k, v in project.part_settings(region).items()})
        settings.setdefault("extruder", "1")
        lines.append(f'    <part id="{number}" subtype="normal_part">')
        lines += [_meta(key, value, 6) for key, value in settings.items()]
        lines.append('      <mesh_stat edges_fixed="0" degenerate_facets="0" facets_removed="0" '
                     'facets_reversed="0" backwards_edges="0"/>')
        lines.append("    </part>")
    x, y, z = project.placement
    lines += ["  </object>", "  <plate>", _meta("plater_id", "1", 4), _meta("plater_name", "", 4),
              _meta("locked", "false", 4), "    <model_instance>", _meta("object_id", str(assembly), 6),
              _meta("instance_id", "0", 6), _meta("identify_id", str(100 + assembly), 6), "    </model_instance>",
              "  </plate>", "  <assemble>",
              f'   <assemble_item object_id="{assembly}" instance_id="0" transform="1 0 0 0 1 0 0 0 1 {x:.6g} '
              f'{y:.6g} {z:.6g}" offset="0 0 0" />', "  </assemble>", "</config>", ""]
    return "\n".join(lines)


def _meta(key: str, value: str, indent: int) -> str:
    return f"{' ' * indent}<metadata key={quoteattr(key)} value={quoteattr(str(value))}/>"


def base_settings() -> dict:
    """The built-in Orca project settings (``data/orca_mk3s.json``) without the note."""
    text = resources.files("wfab.compilers.slicer.data").joinpath("orca_mk3s.json").read_text()
    settings = json.loads(text)
    settings.pop("_note", None)
    return settings


def project_settings(project: Project) -> str:
    """``Metadata/project_settings.config``: JSON, every per-extruder list sized to the extruder count."""
    settings = base_settings()
    count = project.extruder_count
    for key, value in settings.items():
        if isinstance(value, list) and key not in ("printable_area",):
            settings[key] = [value[i] if i < len(value) else value[-1] for i in range(count)]
    for generic, values in project.extruders.items():
        if generic in EXTRUDER_KEYS:
            settings[EXTRUDER_KEYS[generic]] = list(values)
    if project.virtual_extruders:
        settings.update(single_extruder_multi_material="1", manual_filament_change="1", enable_prime_tower="0",
                        change_filament_gcode=toolchange_flow_gcode(
                            project.flow_percent(), "next_extruder",
                            "nozzle_temperature[next_extruder]", project.wait_temperature).replace("\\n", "\n"))
    return json.dumps(settings, indent=4) + "\n"
