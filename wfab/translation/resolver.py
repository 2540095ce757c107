"""The attribute resolver: find the cheapest chain of translation models to what a compiler requires.

The translation graph has the registered models (``wfab.translation.library``) as edges over typed attributes; a
model with several inputs (modulus + toughness) needs all of them. Availability is region-wise: every
solid leaf of the design (an intersection counts as one region) has the attributes attached on its
path to the root. For each region lacking a required attribute the resolver searches for the chain
with the fewest steps, then the lowest total cost, among the models the workflow tag allows (models
tagged ``any`` are always allowed). The chosen models are then applied at the root in dependency
order; each fills only where the design (or an earlier model) has no value, so regions compose.

Chains print themselves: ``shore_hardness --j750_shore@1--> volume_fractions(agilus30, vero)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from wfab.design import attributes
from wfab.design.geometry import Shape
from wfab.design.ir import Node
from wfab.errors import ResolutionError
from wfab.translation import library as models
from wfab.translation.model import TranslationModel, split_key, translate

MAX_STEPS = 4
TRANSFORMS = ("translate", "orthogonal", "scale", "offset", "shell")


@dataclass(frozen=True)
class Chain:
    """A sequence of models turning the ``start`` attributes into the ``goal`` ones."""

    steps: tuple[TranslationModel, ...]
    start: frozenset[str]
    goal: frozenset[str]

    @property
    def cost(self) -> float:
        return sum(step.cost for step in self.steps)

    @property
    def names(self) -> frozenset[str]:
        return frozenset(step.name for step in self.steps)

    def __str__(self) -> str:
        if not self.steps:
            return "(authored)"
        segments, previous = [], None
        for step in self.steps:
            arrow = f" --{step.label}--> {', '.join(step.output_text(k) for k in step.outputs)}"
            if previous is not None and set(step.inputs) <= set(previous.outputs):
                segments[-1] += arrow
            else:
                segments.append(" + ".join(split_key(k)[0] for k in step.inputs) + arrow)
            previous = step
        return "; ".join(segments)


@dataclass(frozen=True)
class Region:
    """A part of the design (a solid leaf or an intersection) and the attribute keys it carries."""

    node: Node
    keys: frozenset[str]
    named: str = ""

    @property
    def label(self) -> str:
        """The nearest user-named ancestor (or the leaf) as ``name#key (file:line)``."""
        return self.named or self.node.label()


@dataclass(frozen=True)
class Resolution:
    """Per-region chains and the models to apply, in dependency order."""

    required: frozenset[str]
    chains: tuple[tuple[Region, Chain], ...]
    models: tuple[TranslationModel, ...]


def required_keys(required: Iterable[str]) -> frozenset[str]:
    """``name`` or ``name:type`` requirements as ``name:type`` keys."""
    keys = set()
    for text in required:
        name, type_ = attributes.key_type(text, "required attribute")
        keys.add(f"{name}:{type_}")
    return frozenset(keys)


def regions(root: Node) -> list[Region]:
    """The design's regions with the attributes each carries (subtracted parts excluded)."""
    found: list[Region] = []
    stack = [(root, frozenset(), "")]
    while stack:
        node, inherited, named = stack.pop()
        named = node.label() if node.name and node.op != "translate_attrs" else named
        op = node.op
        if op == "attribute":
            stack.append((node.children[0], inherited | {f"{node.static[0]}:{node.static[1]}"}, named))
        elif op == "translate_attrs":
            stack.append((node.children[0], inherited | set(node.static[1]), named))
        elif op == "union":
            stack.extend((child, inherited, "") for child in reversed(node.children[: node.static[0]]))
        elif op == "difference" or op in TRANSFORMS:
            stack.append((node.children[0], inherited, named))
        elif op == "intersection":
            from wfab.analysis.catalog import attribute_catalog

            found.append(Region(node, inherited | set(attribute_catalog(node)), named))
        else:
            found.append(Region(node, inherited, named))
    return found


def eligible_models(workflow: str | None) -> list[TranslationModel]:
    """Registered models the workflow allows (all when ``workflow`` is None)."""
    return [m for m in models.registered() if workflow is None or workflow in m.tags or "any" in m.tags]


def _expand(frontier, candidates, goal):
    found, following, seen = [], [], set()
    for steps, have in frontier:
        for model in candidates:
            if model in steps or not set(model.inputs) <= have or set(model.outputs) <= have:
                continue
            chain, grown = (*steps, model), have | set(model.outputs)
            names = frozenset(m.name for m in chain)
            if names in seen:
                continue
            seen.add(names)
            (found if goal <= grown else following).append((chain, grown))
    return found, following


def find_chain(available: Iterable[str], required: Iterable[str], workflow: str | None = None,
               where: str = "") -> Chain:
    """The cheapest chain (fewest steps, then cost) from ``available`` keys to ``required`` ones.

    Raises:
        ResolutionError: No chain (naming what is missing, what is available and the registered routes),
            or two equally good chains (naming both).
    """
    have, goal = frozenset(available), required_keys(required)
    missing = goal - have
    if not missing:
        return Chain((), have, goal)
    candidates = eligible_models(workflow)
    frontier = [((), have)]
    for _ in range(MAX_STEPS):
        found, frontier = _expand(frontier, candidates, missing)
        if found:
            return _choose([Chain(steps, have, missing) for steps, _ in found], workflow, where)
        if not frontier:
            break
    raise _no_path(have, missing, workflow, where)


def _choose(chains: list[Chain], workflow: str | None, where: str) -> Chain:
    best = min(chain.cost for chain in chains)
    cheapest = [chain for chain in chains if abs(chain.cost - best) < 1e-12]
    if len(cheapest) == 1:
        return cheapest[0]
    tags = sorted({tag for chain in cheapest for step in chain.steps for tag in step.tags} - {"any"})
    routes = " | ".join(str(chain) for chain in cheapest)
    raise ResolutionError(
        f"ambiguous translation: {len(cheapest)} equally good chains{_for(workflow)}: {routes}", where,
        f"pick a material system with --workflow / workflow= (tags: {', '.join(tags)}), "
        "or give one model a lower cost")


def _for(workflow: str | None) -> str:
    return f" for workflow {workflow!r}" if workflow else ""


def _no_path(have: frozenset, missing: frozenset, workflow: str | None, where: str) -> ResolutionError:
    routes = []
    for model in models.registered():
        if set(model.outputs) & missing:
            note = "" if model in eligible_models(workflow) else f" [tags {','.join(model.tags)}]"
            routes.append(f"{' + '.join(split_key(k)[0] for k in model.inputs)} --{model.label}--> "
                          f"{', '.join(model.output_text(k) for k in model.outputs)}{note}")
    names = ", ".join(sorted(split_key(k)[0] for k in missing))
    available = ", ".join(sorted(have)) or "no attributes"
    hint = ("registered routes: " + "; ".join(routes)) if routes else "register a model that outputs it"
    return ResolutionError(f"no translation chain provides {names}{_for(workflow)}; available: {available}",
                           where, hint + "; attach one of their inputs or the attribute itself")


def _dependency_order(chosen: Sequence[TranslationModel]) -> tuple[TranslationModel, ...]:
    pending, ordered = list(chosen), []
    while pending:
        produced_later = {k for m in pending for k in m.outputs}
        ready = next((m for m in pending if not (set(m.inputs) & (produced_later - set(m.outputs)))), pending[0])
        ordered.append(ready)
        pending.remove(ready)
    return tuple(ordered)


def plan(design, required: Iterable[str], workflow: str | None = None) -> Resolution:
    """Chains per region and the ordered models :func:`resolve` applies (nothing is built)."""
    root = design.node if isinstance(design, Shape) else design
    goal = required_keys(required)
    chains, chosen, seen = [], [], set()
    for region in regions(root):
        if region.keys in seen:
            continue
        seen.add(region.keys)
        chain = find_chain(region.keys, goal, workflow, where=f"region {region.label}")
        chains.append((region, chain))
        chosen.extend(step for step in chain.steps if step not in chosen)
    return Resolution(goal, tuple(chains), _dependency_order(chosen))


def resolve(design, required: set[str], workflow: str | None = None) -> Shape:
    """``design`` wrapped with the translations that provide ``required`` (unchanged if authored).

    Args:
        design: The design (a :class:`~wfab.design.geometry.Shape`).
        required: Attribute names or ``name:type`` keys a consumer needs.
        workflow: Workflow tag selecting the material system (``j750``, ``foaming-tpu``, ...), or None.

    Raises:
        ResolutionError: A region has no chain, or two chains tie.
    """
    shape = design if isinstance(design, Shape) else Shape(design)
    for model in plan(shape, required, workflow).models:
        shape = translate(shape, model)
    return shape


def explain_chain(design, required: Iterable[str], workflow: str | None = None) -> str:
    """Human-readable chains per region, as ``wfab explain --target`` prints them."""
    resolution = plan(design, required, workflow)
    lines = [f"translation for {', '.join(sorted(resolution.required))}{_for(workflow)}:"]
    for region, chain in resolution.chains:
        have = ", ".join(sorted(split_key(k)[0] for k in region.keys)) or "no attributes"
        lines.append(f"  {region.label} [{have}]: {chain}")
    return "\n".join(lines)


def resolve_for(design: Shape, required: Iterable[str], workflow: str | None = None) -> Shape:
    """The design, wrapped with the cheapest translations that provide ``required`` (region by region); a design
    that already provides them is returned unchanged."""
    return resolve(design, set(required), workflow)


__all__ = ["Chain", "Region", "Resolution", "explain_chain", "find_chain", "plan", "regions", "required_keys",
           "resolve", "resolve_for"]
