"""The resolver: chain search over the model registry, region-wise availability, chain printing."""

from __future__ import annotations

import wfab as wf
from wfab.translation import library as models
from wfab.translation import resolver
from wfab.translation.kinds import ExpressionModel


def _bar():
    return wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65, 85, (-38, 0, 0), (38, 0, 0)))


def _dog_bone():
    gauge = wf.box((60, 10, 4)).with_attribute("modulus", 10.0).with_attribute("toughness", 1.0)
    tabs = [wf.box((25, 20, 4)).translate((dx, 0, 0)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
            for dx in (-40, 40)]
    return wf.union(tabs[0], gauge, tabs[1])


def _applied(design) -> list[str]:
    names, node = [], design.node
    while node.op == "translate_attrs":
        names.append(node.static[0].split("@")[0])
        node = node.children[0]
    return names[::-1]


def test_inkjet_picks_shore_to_fractions_with_or_without_workflow():
    for workflow in ("j750", None):
        chain = resolver.find_chain({"shore_hardness:scalar"}, {"volume_fractions"}, workflow)
        assert str(chain) == "shore_hardness --j750_shore@1--> volume_fractions(agilus30, vero)"
        assert _applied(resolver.resolve(_bar(), {"volume_fractions"}, workflow)) == ["j750_shore"]


def test_foaming_tpu_picks_shore_temperature_flow_from_same_design():
    design = resolver.resolve(_bar(), {"temperature", "flow_rate"}, "foaming-tpu")
    assert _applied(design) == ["tpu_shore_temperature", "tpu_temperature_flow"]
    text = resolver.explain_chain(_bar(), {"temperature", "flow_rate"}, "foaming-tpu")
    assert "shore_hardness --tpu_shore_temperature@1--> temperature --tpu_temperature_flow@1--> flow_rate" in text


def test_foaming_pla_uses_density_chain():
    part = wf.sphere(5).with_attribute("density", 0.6)
    assert _applied(resolver.resolve(part, {"temperature", "flow_rate"}, "foaming-pla")) == [
        "lwpla_density_temperature", "lwpla_temperature_flow"]


def test_authored_attribute_needs_no_translation():
    part = wf.sphere(5).with_attribute("volume_fractions", wf.fractions(vero=1.0))
    assert resolver.resolve(part, {"volume_fractions"}).node == part.node
    assert "(authored)" in resolver.explain_chain(part, {"volume_fractions"})


def test_dog_bone_regions_resolve_to_modulus_toughness_model():
    regions = resolver.regions(_dog_bone().node)
    assert sorted(sorted(r.keys) for r in regions) == [
        ["modulus:scalar", "toughness:scalar"], ["volume_fractions:fractions"], ["volume_fractions:fractions"]]
    plan = resolver.plan(_dog_bone(), {"volume_fractions"}, "j750")
    assert [m.name for m in plan.models] == ["j750_modulus_toughness"]
    assert any(str(chain) == "modulus + toughness --j750_modulus_toughness@1--> volume_fractions(agilus30, vero, "
               "liquid)" for _, chain in plan.chains)


def test_difference_cutters_are_not_regions_and_intersections_are_one():
    cut = wf.difference(_bar(), wf.sphere(3))
    assert len(resolver.regions(cut.node)) == 1
    clipped = wf.intersection(_bar(), wf.plane((0, 0, 1), 2.0))
    (region,) = resolver.regions(clipped.node)
    assert region.keys == {"shore_hardness:scalar"}


def test_fewest_steps_then_cost_and_cost_settles_a_tie():
    colour = wf.sphere(5).with_attribute("color_lab", wf.vec3(50.0, 0.0, 0.0))
    chain = resolver.find_chain({"color_lab:vec3"}, {"color_rgba"})
    assert [s.name for s in chain.steps] == ["lab_to_linear", "linear_to_srgb", "rgb_to_rgba"]
    cheaper = ExpressionModel("test_cheap_flow", ["temperature:scalar"], ["flow_rate:scalar"], lambda t: t * 0.0 + 1,
                              tags=["foaming-tpu", "foaming-pla"], cost=0.5)
    models.register(cheaper)
    try:
        chain = resolver.find_chain({"shore_hardness:scalar"}, {"temperature", "flow_rate"})
        assert [s.name for s in chain.steps] == ["tpu_shore_temperature", "test_cheap_flow"]
    finally:
        models.unregister("test_cheap_flow")
    assert resolver.required_keys(["volume_fractions", "x:vec3"]) == {"volume_fractions:fractions", "x:vec3"}
    assert colour.node.op == "attribute"


def test_format_models_lists_inputs_outputs_tags_ranges():
    text = models.format_models()
    line = next(row for row in text.splitlines() if row.startswith("j750_shore@1"))
    assert "shore_hardness:scalar -> volume_fractions(agilus30, vero)" in line
    assert "j750,inkjet" in line and "40.8..91" in line and "(error)" in line
    assert len([row for row in text.splitlines()[1:] if row.strip()]) == len(models.registered())
