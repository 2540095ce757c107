"""The design language: the node graph, fields, attributes, primitives, geometry, bounds, and the conflict rules
that combine children's values of one attribute."""
