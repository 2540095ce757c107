"""Planning an inkjet compile: every check before any heavy work (grid, materials, colours, disk).

Grid and image axes (the same in every writer): the grid covers the design's bounding box; voxel
``(i, j, k)`` is centred at ``origin + (i + .5, j + .5, k + .5) * voxel`` mm. Slice file ``k`` is layer ``k``
from the build plate up; image column ``i`` is world +x (left to right); image row 0 is the largest ``j``
(world +y points up in the image, so rows are flipped on writing).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.inkjet.color import COLOR_MATERIALS
from wfab.compilers.inkjet.options import COARSE_CELLS, DITHERS, InkjetOptions
from wfab.compilers.inkjet.printers import PrinterProfile, load_printer, validate_voxel
from wfab.compilers.shared.materials import Material, MaterialLibrary, palette_for
from wfab.compilers.shared.preflight import check_free_space, check_grid
from wfab.errors import PlanError
from wfab.kernels.device import resolve_device
from wfab.kernels.grid import Grid
from wfab.kernels.sampling import attribute_requests

DEFAULT_MATERIAL_NOTE = "no material intent: printer default"
PNG_BYTES_PER_PIXEL = 1.2  # conservative compressed size of a two-material RGBA slice, bytes per pixel


@dataclass
class InkjetPlan:
    """A validated inkjet job."""

    design: object
    options: InkjetOptions
    printer: PrinterProfile
    grid: Grid
    attribute: str
    color: bool
    materials: list[Material]
    device: str
    printable: bool
    estimated_bytes: int
    target: str = "inkjet"

    @property
    def scanlines_on_device(self) -> bool:
        """Whether PNG scanlines are prepared on the compile device (auto: CUDA only; never for error
        diffusion, whose labels are made on the host)."""
        if self.options.dither == "error-diffusion":
            return False
        chosen = self.options.scanlines_on_device
        return self.device != "cpu" if chosen is None else bool(chosen)

    @property
    def grid_zyx(self) -> tuple[int, int, int]:
        nx, ny, nz = self.grid.shape
        return nz, ny, nx

    def describe(self) -> dict:
        return {"printer": self.printer.name, "mode": self.printer.mode(self.options.mode).name,
                "grid": {"origin_mm": list(self.grid.origin), "voxel_mm": list(self.grid.voxel),
                         "shape_xyz": list(self.grid.shape)},
                "attribute": self.attribute, "color": self.color, "dither": self.options.dither,
                "seed": self.options.seed, "device": self.device, "printable": self.printable,
                "materials": [m.name for m in self.materials], "notes": self.notes}

    @property
    def notes(self) -> list[str]:
        """What the compile decided for the user (shown by the CLI and kept in the manifest)."""
        name = getattr(self.design.node, "name", "")
        if name.startswith(DEFAULT_MATERIAL_NOTE):
            return [f"the design states no material, so all of it prints in {name.rsplit(' ', 1)[1]} "
                    f"(the {self.printer.name} profile's default material)"]
        return []


def uses_color(design, options: InkjetOptions) -> bool:
    """Whether this compile takes the colour path (RGBA → CMYK + white + clear)."""
    if options.color is not None:
        return bool(options.color)
    catalog = attribute_catalog(design.node)
    return "color_rgba:rgba" in catalog and "volume_fractions:fractions" not in catalog


def _voxel(printer: PrinterProfile, options: InkjetOptions) -> tuple[tuple[float, float, float], bool]:
    pitch = printer.pitch_for(options.mode)
    if options.voxel is not None and options.coarse:
        raise PlanError("give either voxel or coarse, not both", "inkjet options", "drop one of them")
    if options.coarse:
        return tuple(p * c for p, c in zip(pitch, COARSE_CELLS, strict=True)), False
    if options.voxel is None:
        return pitch, True
    voxel = tuple(float(v) for v in options.voxel)
    cells = validate_voxel(printer, voxel, options.mode)
    return voxel, all(c == 1 for c in cells)


def _materials(design, attribute: str, color: bool, printer: PrinterProfile, options: InkjetOptions):
    library = MaterialLibrary.builtin()
    if options.material_library:
        library.load_json(options.material_library, replace=True)
    if color:
        names = COLOR_MATERIALS
    else:
        (request,) = attribute_requests(design, [attribute])
        names = request.materials
    return palette_for(list(names), printer, options.mode, library)


def _check_disk(out: Path | None, grid: Grid, options: InkjetOptions) -> int:
    nx, ny, nz = grid.shape
    estimate = int(nx * ny * max(nz, options.min_slices) * PNG_BYTES_PER_PIXEL * (2 if options.gcvf else 1))
    if out is not None:
        check_free_space(out, estimate)
    return estimate


def make_plan(design, options: InkjetOptions, out: Path | None = None) -> InkjetPlan:
    """Validate an inkjet compile of ``design`` and decide its grid, materials and device."""
    if options.dither not in DITHERS:
        raise PlanError(f"unknown dither {options.dither!r}", "inkjet options", f"choose one of {', '.join(DITHERS)}")
    if options.min_slices < 0:
        raise PlanError(f"min_slices must be >= 0, got {options.min_slices}", "inkjet options")
    printer = load_printer(options.printer)
    printer.mode(options.mode)
    voxel, printable = _voxel(printer, options)
    grid = Grid.covering(design, voxel)
    check_grid(grid, "inkjet grid", printer.tray_mm, printer.name)
    color = uses_color(design, options)
    attribute = "color_rgba" if color else "volume_fractions"
    materials = _materials(design, attribute, color, printer, options)
    device = resolve_device(options.device)
    estimate = _check_disk(out, grid, options)
    return InkjetPlan(design, options, printer, grid, attribute, color, materials, device, printable, estimate)
