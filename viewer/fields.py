"""What the viewer shows of a design: its attributes (and, for a target, the realization attributes the
resolver adds), sampled on a voxel grid with the same generated kernels the compilers use, and probed at
points with :func:`wfab.sample`.

All coordinates are millimetres. Sampled grids are ``pyvista.ImageData`` with point arrays ``sdf`` and,
per attribute key ``name:type``, ``v:<key>`` (values, one column per component) and ``d:<key>`` (1 where
defined).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.design import attributes
from wfab.errors import DesignError
from wfab.kernels.grid import Grid
from wfab.kernels.sampling import sample, sample_grid

from .headless import import_pyvista


@dataclass(frozen=True)
class AttributeEntry:
    """One attribute the viewer can show.

    Attributes:
        key: ``name:type``.
        name: Attribute name.
        type: ``scalar``, ``vec3``, ``rgba`` or ``fractions``.
        role: ``design`` (source or intent, as written in the design) or ``realization`` (what the target
            requires, as the resolver supplies it: translated, or authored where the design gives it).
        units: Display units ("" when none are registered).
        materials: Component order of a fractions attribute.
    """

    key: str
    name: str
    type: str
    role: str
    units: str = ""
    materials: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        units = f", {self.units}" if self.units else ""
        return f"{self.name} ({self.role}{units})"

    @property
    def is_colour(self) -> bool:
        return self.type in ("rgba", "vec3") and self.name.startswith("color")


def _entries(design, role: str, skip: set[str]) -> list[AttributeEntry]:
    result = []
    for key, info in sorted(attribute_catalog(design.node).items()):
        if key in skip:
            continue
        spec = attributes.lookup(info.name)
        units = spec.units if spec is not None and spec.type == info.type else ""
        result.append(AttributeEntry(key, info.name, info.type, role, units, tuple(sorted(info.materials))))
    return result


@dataclass
class ProbeResult:
    """Values at one point: ``sdf`` (mm) and, per attribute key, the value list or None where undefined."""

    point: tuple[float, float, float]
    sdf: float
    values: dict[str, list[float] | None] = field(default_factory=dict)


class DesignFields:
    """A design prepared for viewing: optionally resolved for a compile target.

    Args:
        design: The design (a wf shape).
        target: Compiler name; its required attributes are resolved and shown as realization attributes.
        workflow: Workflow tag for the resolver.
        device: Warp device for sampling (None: CUDA when present, else the CPU).
    """

    def __init__(self, design, target: str | None = None, workflow: str | None = None, device: str | None = None):
        self.design, self.target, self.device = design, target, device
        self.viewed, self.chain, required = design, "", set()
        if target:
            self.viewed, self.chain, required = _resolve(design, target, workflow)
        own = [e for e in _entries(design, "design", set()) if e.name not in required]
        self.entries = own + _entries(self.viewed, "realization", {e.key for e in own})
        if design.bounds() is None:
            raise DesignError("the design is unbounded, so it cannot be previewed", where=design.node.label(),
                              hint="intersect it with a bounded body (wf.box(...) & ...)")

    def entry(self, key: str) -> AttributeEntry:
        """The entry for ``key`` (``name:type`` or a unique bare name)."""
        for entry in self.entries:
            if key in (entry.key, entry.name):
                return entry
        known = ", ".join(e.key for e in self.entries) or "none"
        raise DesignError(f"the design has no attribute {key!r} to show", where=self.design.node.label(),
                          hint=f"attributes: {known}")

    def grid(self, resolution: int) -> Grid:
        """A grid with ``resolution`` voxels along the longest side, padded by two voxels."""
        lo, hi = self.viewed.bounds()
        pitch = float(np.max(np.asarray(hi) - np.asarray(lo))) / max(int(resolution), 2)
        return Grid.covering(self.viewed, pitch, padding=2 * pitch)

    def sample_image(self, resolution: int, keys: list[str] | None = None, progress=None):
        """Sample geometry and attributes (default: all) into a ``pyvista.ImageData`` (point data, mm).

        ``progress(stage, fraction)`` is called as slabs complete (from the sampling thread).
        """
        pv = import_pyvista()
        keys = [e.key for e in self.entries] if keys is None else keys
        grid = self.grid(resolution)
        slabs = list(sample_grid(self.viewed, grid, keys, device=self.device, progress=progress))
        image = pv.ImageData(dimensions=grid.shape, spacing=grid.voxel,
                             origin=tuple(o + v / 2 for o, v in zip(grid.origin, grid.voxel, strict=True)))
        image.point_data["sdf"] = np.concatenate([s.sdf for s in slabs]).ravel()  # x fastest, as VTK expects
        for key in keys:
            name = self.entry(key).name
            values = np.concatenate([s.values[name] for s in slabs])
            image.point_data[f"v:{key}"] = values.reshape(image.n_points, -1).astype(np.float32)
            image.point_data[f"d:{key}"] = np.concatenate([s.defined[name] for s in slabs]).ravel().astype(np.uint8)
        return image

    def probe(self, point, decimals: int = 4) -> ProbeResult:
        """Every attribute at ``point`` (mm, rounded to ``decimals``), exactly as :func:`wfab.sample` gives it."""
        point = tuple(round(float(c), decimals) for c in point)
        keys = [e.key for e in self.entries]
        result = sample(self.viewed, [point], keys, device=self.device)
        out = ProbeResult(point, float(result.sdf[0]))  # type: ignore[arg-type]
        for key in keys:
            name = self.entry(key).name
            value = np.atleast_1d(np.asarray(result.values[name][0], dtype=float))
            out.values[key] = [float(v) for v in value] if result.defined[name][0] else None
        return out


def _resolve(design, target: str, workflow: str | None):
    from wfab.compilers.base import get_compiler
    from wfab.translation.resolver import explain_chain, resolve_for

    compiler = get_compiler(target)
    required = compiler.required_attributes(design, compiler.make_options())
    names = {str(name).split(":")[0] for name in required}
    return resolve_for(design, required, workflow), explain_chain(design, required, workflow), names


def display_scalars(image, entry: AttributeEntry, material: str | None = None, printed: bool = False):
    """Set ``value`` (scalar, NaN where undefined inside) or ``rgb`` (uint8 colours) on ``image`` for ``entry``.

    Outside the body the field's own (extrapolated) values are kept, so the surface interpolates cleanly.
    With ``printed``, a colour attribute shows the inkjet colour model's predicted print (out of gamut hatched,
    :mod:`.printed`) where it is seen (inside, and the voxel round the surface); returns the out-of-gamut
    share then (else None).
    """
    values = np.asarray(image.point_data[f"v:{entry.key}"]).reshape(image.n_points, -1)
    sdf = np.asarray(image.point_data["sdf"])
    usable = (np.asarray(image.point_data[f"d:{entry.key}"]) > 0) | (sdf > 0)
    for stale in ("value", "rgb"):
        if stale in image.point_data:
            del image.point_data[stale]
    if entry.is_colour:
        rgb = np.where(usable[:, None], np.clip(values[:, :3], 0, 1), 0.5)
        if not printed:
            image.point_data["rgb"] = (rgb * 255).astype(np.uint8)
            return None
        cached = f"p:{entry.key}"  # the prediction, computed once per sampled grid
        if cached not in image.point_data:
            from .printed import predicted_print

            pitch = float(min(image.spacing))
            seen = usable & (sdf <= 1.5 * pitch)
            colours, share = predicted_print(rgb[seen], np.ones(int(seen.sum()), dtype=bool),
                                             np.asarray(image.points)[seen], pitch)
            out = (rgb * 255).astype(np.uint8)
            out[seen] = colours
            image.point_data[cached], image.field_data[cached] = out, np.array([share])
        image.point_data["rgb"] = np.asarray(image.point_data[cached])
        return float(image.field_data[cached][0])
    image.point_data["value"] = np.where(usable, scalar_column(values, entry, material), np.nan)
    return None


def scalar_column(values: np.ndarray, entry: AttributeEntry, material: str | None = None) -> np.ndarray:
    """One scalar per point: the value, one material's fraction, or a vector's magnitude."""
    if entry.type == "fractions":
        if material is None:
            return values[:, 0]
        wanted = material.lower()
        if wanted not in entry.materials:
            raise DesignError(f"material {material!r} is not among {entry.name}'s materials",
                              where=entry.key, hint=f"materials: {', '.join(entry.materials)}")
        return values[:, entry.materials.index(wanted)]
    return values[:, 0] if values.shape[1] == 1 else np.linalg.norm(values, axis=1)
