"""GrabCAD Voxel Print ``.gcvf`` archive writer: the one place that knows this format.

A ``.gcvf`` is a zip of the slice PNGs plus ``ConfigFile.xml``. There is no official schema; the layout
written here is the one the public GCVF writer and browser viewer agree on (reverse-engineered by third
parties)::

    <GCVF>
      <Version>2</Version>
      <Resolution><XDpi>600</XDpi><YDpi>300</YDpi><SliceThicknessNanoMeter>27000</SliceThicknessNanoMeter></Resolution>
      <SliceDimensions><SliceWidth>W</SliceWidth><SliceHeight>H</SliceHeight></SliceDimensions>
      <SliceRange><StartIndex>0</StartIndex><NumberOfSlices>N</NumberOfSlices></SliceRange>
      <BitDepth>4</BitDepth><MaxNumberOfColors>6</MaxNumberOfColors>
      <DataSemantics>Materials</DataSemantics><CreationMode>MODEL_ONLY</CreationMode>
      <ImageFilePrefix>slice_</ImageFilePrefix>
      <MaterialList>
        <BackGroundMaterialRGBA>255 255 255 255</BackGroundMaterialRGBA>
        <Material><Name>VeroCyan</Name><RGBA>0 90 158 255</RGBA><VoxelCount>1234</VoxelCount></Material>
      </MaterialList>
    </GCVF>

Inside the archive slice ``k`` is named ``<ImageFilePrefix><k>.png`` (no zero padding), indices run from
``StartIndex`` (0) without gaps, and every slice has the same size (read from the PNG headers). RGBA is four
space-separated integers; ``BitDepth`` is bytes per pixel (32-bit RGBA). Materials with no voxels are left
out, as the public writer does; the background colour is never counted.

A preview (a voxel coarser than the printer's cell) is written with its true resolution, so the archive
describes its slices honestly, and ``CreationMode`` ``PREVIEW_NOT_PRINTABLE`` plus a comment say it must
not be sent to a printer.
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from wfab.compilers.inkjet.printers import MM_PER_INCH, PrinterProfile
from wfab.compilers.shared.archive import write_stored_zip
from wfab.compilers.shared.materials import BACKGROUND_RGBA, Material
from wfab.errors import OutputError, PlanError

CONFIG_NAME = "ConfigFile.xml"
NANOMETRES_PER_MM = 1_000_000
GCVF_VERSION = 2
BYTES_PER_PIXEL = 4
START_INDEX = 0
PRINTABLE_MODE = "MODEL_ONLY"
PREVIEW_MODE = "PREVIEW_NOT_PRINTABLE"
_PNG_HEAD = struct.Struct(">8sI4sIIBB")


@dataclass(frozen=True)
class SliceLayout:
    """What ``ConfigFile.xml`` says about the slices (lengths in mm, resolution in dpi / nm)."""

    x_dpi: int
    y_dpi: int
    thickness_nm: int
    width: int
    height: int
    count: int
    colour_limit: int
    printable: bool


def slice_layout(printer: PrinterProfile, mode: str | None, slice_files: list[Path],
                 preview_voxel_mm: tuple[float, float, float] | None = None) -> SliceLayout:
    """The resolution and size of a slice stack: the printer mode's, or a preview's own when its voxel is given.

    Raises:
        PlanError: No slices, or slices that are not 8-bit RGBA PNGs of one size.
    """
    width, height = _common_size(slice_files)
    layer = printer.mode(mode)
    if preview_voxel_mm is None:
        x_dpi, y_dpi, thickness = printer.dpi[0], printer.dpi[1], layer.layer_mm
    else:
        x_dpi, y_dpi = (round(MM_PER_INCH / float(size)) for size in preview_voxel_mm[:2])
        thickness = float(preview_voxel_mm[2])
    return SliceLayout(x_dpi, y_dpi, round(thickness * NANOMETRES_PER_MM), width, height, len(slice_files),
                       layer.colour_limit, preview_voxel_mm is None)


def config_xml(layout: SliceLayout, prefix: str, materials_with_counts: list[tuple[Material, int]],
               background: tuple[int, int, int, int] = BACKGROUND_RGBA) -> bytes:
    """The ``ConfigFile.xml`` text (UTF-8 bytes) for a slice stack of this layout."""
    root = ET.Element("GCVF")
    if not layout.printable:
        root.append(ET.Comment(" preview at a coarser voxel than the printer's: NOT PRINTABLE "))
    _text(root, "Version", GCVF_VERSION)
    _group(root, "Resolution", XDpi=layout.x_dpi, YDpi=layout.y_dpi, SliceThicknessNanoMeter=layout.thickness_nm)
    _group(root, "SliceDimensions", SliceWidth=layout.width, SliceHeight=layout.height)
    _group(root, "SliceRange", StartIndex=START_INDEX, NumberOfSlices=layout.count)
    _text(root, "BitDepth", BYTES_PER_PIXEL)
    _text(root, "MaxNumberOfColors", layout.colour_limit)
    _text(root, "DataSemantics", "Materials")
    _text(root, "CreationMode", PRINTABLE_MODE if layout.printable else PREVIEW_MODE)
    _text(root, "ImageFilePrefix", prefix)
    material_list = ET.SubElement(root, "MaterialList")
    _text(material_list, "BackGroundMaterialRGBA", _rgba_text(background))
    for material, count in materials_with_counts:
        if int(count) > 0:
            _group(material_list, "Material", Name=material.name, RGBA=_rgba_text(material.rgba), VoxelCount=int(count))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def archive_names(prefix: str, count: int) -> list[str]:
    """Names of the slices inside the archive: ``<prefix><StartIndex + k>.png``."""
    return [f"{prefix}{START_INDEX + k}.png" for k in range(count)]


def write_gcvf(path: str | Path, slice_files: list[Path], printer: PrinterProfile, mode: str | None,
               materials_with_counts: list[tuple[Material, int]], *, prefix: str = "slice_",
               background: tuple[int, int, int, int] = BACKGROUND_RGBA,
               preview_voxel_mm: tuple[float, float, float] | None = None) -> Path:
    """Write a ``.gcvf`` archive of the slices and their ``ConfigFile.xml`` (atomically).

    Args:
        path: The archive to write.
        slice_files: Slice PNGs in layer order (bottom first); renamed inside the archive after ``prefix``.
        printer: Target printer (dpi, layer thickness, colour limit).
        mode: Layer mode; the printer's default when ``None``.
        materials_with_counts: Each material of the palette with its voxel count, in label order.
        prefix: ``ImageFilePrefix``: slice ``k`` is archived as ``<prefix><k>.png``.
        background: The slices' background colour (never a material).
        preview_voxel_mm: The voxel size (mm) of a preview coarser than the printer cell; the archive then
            states that resolution and is marked not printable. ``None`` for a print at the printer's cell.

    Raises:
        PlanError: No slices, slices of different sizes, a bad prefix or more materials than the mode allows.
        OutputError: The archive cannot be written.
    """
    _check_inputs(slice_files, printer, mode, materials_with_counts, prefix)
    layout = slice_layout(printer, mode, slice_files, preview_voxel_mm)
    xml = config_xml(layout, prefix, materials_with_counts, background)
    members = [(CONFIG_NAME, xml), *zip(archive_names(prefix, len(slice_files)), slice_files, strict=True)]
    return write_stored_zip(path, members, label="GCVF archive")


def _text(parent: ET.Element, tag: str, value) -> ET.Element:
    element = ET.SubElement(parent, tag)
    element.text = str(value)
    return element


def _group(parent: ET.Element, tag: str, **children) -> ET.Element:
    group = ET.SubElement(parent, tag)
    for child, value in children.items():
        _text(group, child, value)
    return group


def _rgba_text(rgba) -> str:
    return " ".join(str(int(value)) for value in rgba)


def _common_size(slice_files: list[Path]) -> tuple[int, int]:
    sizes = {}
    for slice_file in slice_files:
        sizes.setdefault(_png_size(Path(slice_file)), slice_file)
    if len(sizes) != 1:
        shown = ", ".join(f"{w}x{h} ({Path(f).name})" for (w, h), f in list(sizes.items())[:3])
        raise PlanError(f"slices differ in size: {shown}", "write_gcvf", "every slice of a stack has one size")
    return next(iter(sizes))


def _png_size(path: Path) -> tuple[int, int]:
    try:
        with open(path, "rb") as stream:
            head = stream.read(_PNG_HEAD.size)
    except OSError as error:
        raise OutputError(f"cannot read slice: {error.strerror or error}", str(path),
                          "write the slice stack before archiving it") from error
    if len(head) < _PNG_HEAD.size:
        raise PlanError("slice is not a PNG (too short)", str(path), "archive the PNGs the slice writer made")
    signature, _, tag, width, height, depth, colour_type = _PNG_HEAD.unpack(head)
    if signature != b"\x89PNG\r\n\x1a\n" or tag != b"IHDR" or (depth, colour_type) != (8, 6):
        raise PlanError("slice is not an 8-bit RGBA PNG", str(path), "Voxel Print reads 32-bit RGBA slices only")
    return width, height


def _check_inputs(slice_files: list[Path], printer: PrinterProfile, mode: str | None,
                  materials_with_counts: list[tuple[Material, int]], prefix: str) -> None:
    if not slice_files:
        raise PlanError("no slice files to archive", "write_gcvf", "write the slice stack first")
    if not prefix or "/" in prefix or "\\" in prefix:
        raise PlanError(f"slice prefix {prefix!r} is empty or contains a path separator", "write_gcvf",
                        "give a plain file name prefix such as 'slice_'")
    limit = printer.mode(mode).colour_limit
    if len(materials_with_counts) > limit:
        raise PlanError(f"{len(materials_with_counts)} materials but {printer.name} allows {limit}",
                        "write_gcvf", "use palette_for to choose the materials")
