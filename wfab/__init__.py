"""wfab: design-intent compilation for heterogeneous (multi-material, multi-process) 3D printing.

Describe an object once as implicit geometry (signed distance, mm, negative inside) plus named, typed
attribute fields; wfab composes them, lowers them through translation models and compiles them, slab by
slab in generated Warp kernels, for inkjet, extrusion and slicer targets.

The stages are subpackages: ``design`` (the language), ``analysis`` (what kernels need to know of a design),
``translation`` (models, tables, resolver, calibration), ``sampled`` (volumes and meshes), ``lattices``, and
``cli``; ``wfab.kernels``, ``wfab.compilers`` and ``wfab.viewer`` follow them. The public names below are
imported the first time they are used, so ``import wfab`` is quick and a command loads only what it runs.
"""

from . import start_up  # first: the CLI's Ctrl-C while importing (stdlib only)

# isort: split
import importlib  # noqa: E402

from .errors import (  # noqa: E402
    AttributeTypeError,
    DesignError,
    DesignFileError,
    OutOfRangeError,
    PlanError,
    ResolutionError,
    UnboundedGeometryError,
    UndefinedAttributeError,
    WfabError,
)

_PUBLIC = {
    "wfab.design.attributes": ("AttributeSpec", "declare_attribute"),
    "wfab.design.fields": ("D", "Field", "X", "Y", "Z", "acos", "as_field", "asin", "atan", "atan2", "ceil", "clamp",
                           "constant", "cos", "exp", "field", "floor", "fract", "fractions", "length", "lerp", "log",
                           "log10", "sign", "sin", "smoothstep", "sqrt", "tan", "vec3", "vec4", "where"),
    "wfab.design.geometry": ("Shape", "box", "capsule", "cone", "cylinder", "diamond", "difference", "ellipsoid",
                             "gyroid", "intersection", "plane", "register_primitive", "rounded_box", "schwarz_p",
                             "sphere", "torus", "union"),
    "wfab.design.gradients": ("boundary", "cylindrical", "linear", "periodic", "radial", "spherical"),
    "wfab.design.primitives": ("Primitive",),
    "wfab.lattices": ("lattice",),
    "wfab.translation.defined": ("check_defined", "require_defined"),
    "wfab.translation.resolver": ("resolve",),
    "wfab.translation.table_nd": ("LookupNDModel", "TableND", "lookupnd"),
    "wfab.translation.model": ("TranslationModel", "translate"),
    "wfab.sampled.sources": ("SampledShape", "height_map", "image_plate", "mesh", "threshold", "volume"),
    "wfab.kernels.grid": ("Grid", "LayerGrid"),
    "wfab.kernels.sampling": ("GridSlab", "LayerSample", "PolylineSample", "SampleResult", "sample", "sample_grid",
                              "sample_layers", "sample_polyline"),
}
_WHERE: dict[str, tuple[str, str | None]] = {name: (module, name) for module, names in _PUBLIC.items()
                                             for name in names}
_WHERE.update({"abs": ("wfab.design.fields", "abs_"), "max": ("wfab.design.fields", "max_"),
               "min": ("wfab.design.fields", "min_"), "pow": ("wfab.design.fields", "pow_"),
               "models": ("wfab.translation.library", None), "lattices": ("wfab.lattices", None)})

__version__ = "0.1.0"

if not start_up.is_cli():
    start_up.release()


def __getattr__(name: str):
    """A public name, imported from its stage on first use."""
    if name not in _WHERE:
        raise AttributeError(f"module 'wfab' has no attribute {name!r}")
    module_name, attribute = _WHERE[name]
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


def compile(design, target: str, out, progress=None, workflow: str | None = None, **options):  # noqa: A001
    """Compile ``design`` for ``target`` into the folder ``out``; returns the manifest.

    Example: ``wf.compile(design, target="inkjet", out="out/bar", dither="blue-noise")``.
    """
    from wfab.compilers.base import compile_design

    return compile_design(design, target, out, progress=progress, workflow=workflow, **options)


__all__ = [
    "AttributeSpec", "AttributeTypeError", "compile", "D", "DesignError", "DesignFileError", "Field", "Grid",
    "GridSlab", "OutOfRangeError", "ResolutionError", "TranslationModel", "check_defined", "models", "resolve",
    "translate", "LookupNDModel", "TableND", "lookupnd", "SampledShape", "height_map", "image_plate", "mesh",
    "threshold", "volume",
    "PlanError", "SampleResult", "Shape", "UnboundedGeometryError", "UndefinedAttributeError", "WfabError", "X",
    "Y", "Z", "abs", "acos", "as_field", "asin", "atan", "atan2", "boundary", "box", "capsule", "ceil", "clamp",
    "cone", "constant", "cos", "cylinder", "cylindrical", "declare_attribute", "diamond", "difference",
    "ellipsoid", "exp", "field", "floor", "fract", "fractions", "gyroid", "intersection", "length", "lerp",
    "linear", "log", "log10", "max", "min", "periodic", "plane", "pow", "radial", "require_defined",
    "rounded_box", "register_primitive", "Primitive", "sample", "sample_grid", "sample_layers", "sample_polyline",
    "LayerGrid", "LayerSample", "PolylineSample", "schwarz_p", "sign", "sin", "smoothstep", "sphere", "spherical",
    "sqrt", "tan", "torus", "union", "vec3", "vec4", "where", "lattice", "lattices",
]
