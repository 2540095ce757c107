"""Human-readable views of a design: the node tree, its attributes, keys and generated source."""

from __future__ import annotations

from wfab.analysis.catalog import attribute_catalog
from wfab.design.geometry import Shape
from wfab.design.ir import Node

_FIELD_OPS = {"const", "coord", "distance", "unary", "binary", "where", "compose", "component", "arg",
              "attr_ref", "lookup1d", "lookup2d", "lookupnd", "sampled"}


def _describe(node: Node) -> str:
    params = ", ".join(f"{p:g}" for p in node.params[:9]) + (" ..." if len(node.params) > 9 else "")
    title = f"{node.name} = " if node.name else ""
    if node.op == "attribute":
        return f"{title}attribute {node.static[0]}:{node.static[1]}  ({node.site})"
    if node.op in ("union", "intersection", "difference"):
        count, smooth, table = node.static
        rules = ", ".join(f"{p}={k}" for p, k, _ in table) or "priority"
        blend = f" k={node.params[0]:g}" if smooth else ""
        return f"{title}{node.op}{blend} [resolvers: {rules}]  ({node.site})"
    if node.op == "translate_attrs":
        return f"{title}translate {node.static[0]} -> {', '.join(node.static[1])}  ({node.site})"
    return f"{title}{node.op}({params})  ({node.site})"


def tree_lines(node: Node, indent: str = "") -> list[str]:
    """The geometry tree, one node per line (fields shown as their attribute lines)."""
    lines = [indent + _describe(node)]
    if node.op == "attribute":
        children = node.children[:1]
    elif node.op in ("union", "intersection", "difference"):
        children = node.children[: node.static[0]]
    elif node.op == "translate_attrs":
        children = node.children[:1]
    else:
        children = [c for c in node.children if c.op not in _FIELD_OPS]
    for child in children:
        lines.extend(tree_lines(child, indent + "  "))
    return lines


def explain(design: Shape, source: bool = False) -> str:
    """The text ``wfab explain`` prints."""
    from wfab.kernels.sampling import attribute_requests

    root = design.node
    lines = [f"content key:   {root.key}", f"structure key: {root.structure_key}"]
    bounds = design.bounds()
    lines.append("bounds (mm):   " + ("unbounded" if bounds is None else
                                      f"{tuple(round(float(v), 4) for v in bounds[0])} .. "
                                      f"{tuple(round(float(v), 4) for v in bounds[1])}"))
    lines.append("", )
    lines.append("tree:")
    lines.extend("  " + line for line in tree_lines(root))
    catalog = attribute_catalog(root)
    lines.append("")
    lines.append("attributes (defined over the domain of each carrier):")
    for key, info in sorted(catalog.items()):
        mats = f" materials={sorted(info.materials)}" if info.materials else ""
        carriers = "; ".join(c.children[0].label() if c.op == "attribute" else c.label() for c in info.carriers)
        lines.append(f"  {key}{mats}: on {carriers}")
    if not catalog:
        lines.append("  (none)")
    if source:
        from wfab.kernels.codegen import lower
        from wfab.kernels.render import render_module

        program = lower(root, attribute_requests(design, sorted(catalog)))
        lines += ["", f"generated Warp source ({len(program.params)} params):", render_module(program)]
    return "\n".join(lines)


def info(design: Shape) -> str:
    """The text ``wfab info`` prints: bounds, attributes, node count, key."""
    root = design.node
    bounds = design.bounds()
    count = sum(1 for _ in root.walk())
    text = [f"key: {root.key}", f"nodes: {count}",
            "bounds (mm): " + ("unbounded" if bounds is None else
                               f"min {bounds[0].round(4).tolist()} max {bounds[1].round(4).tolist()} "
                               f"size {(bounds[1] - bounds[0]).round(4).tolist()}")]
    catalog = attribute_catalog(root)
    text.append("attributes: " + (", ".join(sorted(catalog)) or "none"))
    return "\n".join(text)
