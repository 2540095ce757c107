"""Ids that name one VTK object for its whole life, for trame-vtk's scene synchronisation.

trame-vtk names every object it sends to vtk.js by its C++ address (``reference_id``), and vtk.js keeps the
objects it built under those names. When a scene is redrawn, the old actors, mappers, lookup tables and
properties are freed and the new ones are often allocated at the same addresses: an actor's address can come
back as a lookup table's. Where vtk.js still holds the old object under that name (the deps of an actor whose
address a new actor took are never released there), it updates the old object instead of building a new one,
and hands, say, a property to a mapper as its lookup table. The next render then fails with
``TypeError: r.build is not a function`` (vtk.js's mapper calling ``lookupTable.build()``) and that tab
applies no scene again.

:func:`install` makes the name ``address`` for the first object seen at an address and ``address-N`` for the
N-th one after it was freed (counted through VTK's ``DeleteEvent``), so a name is never reused for another
object, while the ids of objects that live (the render window, renderer, camera) do not change.
"""

from __future__ import annotations

import sys

_deaths: dict[str, int] = {}  # address -> how many watched objects there were freed
_watched: set[str] = set()  # addresses whose current object has a DeleteEvent observer


def object_id(ref) -> str:
    """The id trame-vtk sends for the VTK object ``ref``: its address, with a suffix once the address is reused."""
    if not ref:
        return "0x0"
    try:
        address = ref.__this__[1:17]
    except Exception:  # not a VTK object: as trame-vtk names it
        return str(ref)[-12:-1]
    if address not in _watched:
        from vtkmodules.vtkCommonCore import vtkCommand

        _watched.add(address)
        ref.AddObserver(vtkCommand.DeleteEvent, lambda *_: _freed(address))
    deaths = _deaths.get(address, 0)
    return address if deaths == 0 else f"{address}-{deaths}"


def _freed(address: str) -> None:
    _watched.discard(address)
    _deaths[address] = _deaths.get(address, 0) + 1


def install() -> None:
    """Replace trame-vtk's ``reference_id`` by :func:`object_id` in every module that bound it (idempotent)."""
    import trame_vtk
    import trame_vtk.modules.vtk.protocols.local_rendering  # noqa: F401 - binds reference_id
    import trame_vtk.modules.vtk.serializers as serializers
    import trame_vtk.widgets.vtk.common  # noqa: F401 - binds reference_id
    from trame_vtk.modules.vtk.serializers import utils

    originals = {utils.reference_id, trame_vtk.reference_id, serializers.reference_id} - {object_id}
    for name, module in list(sys.modules.items()):
        if name.startswith("trame_vtk") and getattr(module, "reference_id", None) in originals:
            module.reference_id = object_id
