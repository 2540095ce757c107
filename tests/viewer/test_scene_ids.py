"""The ids the viewer's scenes go to vtk.js under (trame-vtk's serializer, as ``VtkLocalView.update`` sends
them): an id that has left the scene never comes back for another object. vtk.js keeps what it built under
each id and updates, rather than builds, an object whose id it knows; an id reused for a new object (VTK
freeing an actor and allocating a lookup table at its address) gave that tab a stale object of another type
and the browser error "r.build is not a function", after which the tab applied no scene again."""

import pytest

import wfab as wf
from wfab.viewer.design_app import DesignApp
from wfab.viewer.fields import DesignFields
from wfab.viewer.sampler import SharedSampling

REDRAWS = 40


def scene_objects(state: dict, found: dict | None = None) -> dict:
    """{id: type} of every object in a serialized scene (the tree of ``dependencies``)."""
    found = {} if found is None else found
    for child in state.get("dependencies") or []:
        found[child["id"]] = child["type"]
        scene_objects(child, found)
    return found


def serialized(window, context, full: bool) -> dict:
    """The scene of ``window`` as trame-vtk's local-rendering protocol serializes it (delta, or full state)."""
    from trame_vtk.modules.vtk import serializers

    context.set_ignore_last_dependencies(full)
    state = serializers.serialize(None, window, serializers.reference_id(window), context, 1)
    context.set_ignore_last_dependencies(False)
    return state


@pytest.fixture(scope="module")
def app():
    pytest.importorskip("trame_vtk")
    design = wf.box((20, 20, 6)).with_attribute("shore_hardness", wf.linear(60, 90, (-10, 0, 0), (10, 0, 0)))
    design = design.with_attribute("color_rgba", wf.vec4(0, 1, 0, 1))
    fields = DesignFields(design, device="cpu")
    sampling = SharedSampling(fields, coarse=16, fine=16)
    sampling.image = fields.sample_image(16)
    session = DesignApp(fields, sampling)
    session._sampling_changed(image=True)  # the first picture, as when the sampling finishes
    yield session
    session.close()


def test_an_id_that_left_the_scene_never_names_a_new_object(app):
    from trame_vtk.modules.vtk import serializers

    serializers.initialize_serializers()
    context = serializers.SynchronizationContext()
    attributes = ["shore_hardness:scalar", "color_rgba:rgba", ""]
    shown, retired, ever = {}, set(), {}
    for step in range(REDRAWS):  # what a user does: attributes, presets, probes, cuts, each a new scene
        app.state.attribute = attributes[step % 3]
        app.state.plane0_on = step % 4 == 1
        app.state.mode = "volume" if step % 6 == 3 else "surface"  # an uncut volume is drawn in the browser too
        if step % 5 == 2:
            app.show_probe(app.fields.probe([step % 7 - 3.0, 0.0, 0.0]))
        app.apply_camera(("iso", "top", "front")[step % 3], 800, 600)
        app.redraw()
        serialized(app.plotter.ren_win, context, full=False)  # the delta the tab applies, then the full state
        now = scene_objects(serialized(app.plotter.ren_win, context, full=True))
        back = {i: f"was {ever[i]}, now {now[i]}" for i in set(now) & retired}
        assert not back, f"redraw {step}: ids of freed objects sent again for new ones: {back}"
        retired |= set(shown) - set(now)
        ever.update(now)
        shown = now
    assert len(retired) > 5 * REDRAWS  # every redraw replaced the scene's actors, mappers and lookup tables
    assert {"vtkLookupTable", "vtkMapper", "vtkPolyData", "vtkVolume", "vtkImageData"} <= set(ever.values())
