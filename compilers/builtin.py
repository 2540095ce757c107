"""The built-in compilers by target name: the module that registers each, imported when that target is used
(a compile loads its own target's dependencies, not every target's)."""

BUILTIN = {
    "fea": "wfab.compilers.fea.compiler",
    "inkjet": "wfab.compilers.inkjet.compiler",
    "mex": "wfab.compilers.mex.compiler",
    "orcaslicer": "wfab.compilers.slicer.compiler",
    "prusaslicer": "wfab.compilers.slicer.compiler",
    "raster": "wfab.compilers.raster.compiler",
    "vdb": "wfab.compilers.vdb.compiler",
}
