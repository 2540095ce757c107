"""N-input lookup tables: a regular grid over N axes (linear or log10), multilinear interpolation, and a
per-node validity mask — the ``lookupnd`` expression op and the :class:`LookupNDModel` translation model.

A point is defined where it lies on the table and all ``2^N`` corners of its cell are valid (the same edge
rule as the 2-D tables). Values and mask are kernel input arrays found by a content id, so a recalibrated
table of the same shape reuses the compiled kernel. Node layout:
``Node("lookupnd", (table_id, width, "vec", (), logs, counts), axis ends, inputs)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from wfab.design.extensions import register_expression_op
from wfab.design.fields import Field, as_field
from wfab.design.ir import Node
from wfab.errors import DesignError
from wfab.translation.kinds import columns_to_output
from wfab.translation.model import TranslationModel

from .calibration.model_info import parameters_hash
from .calibration.tables import AxisSpec
from .table_ops import TABLE_FUNCS, axis_index, device_array


@dataclass(frozen=True)
class TableND:
    """A calibration table over N regular axes.

    Attributes:
        name: Table name (for messages).
        axes: One :class:`~wfab.translation.calibration.tables.AxisSpec` per input.
        values: ``(n_1, ..., n_N, k)`` outputs at the nodes.
        valid: ``(n_1, ..., n_N)`` bool, which nodes hold a usable value.
        output_names: The k output names (materials for fractions).
    """

    name: str
    axes: tuple[AxisSpec, ...]
    values: np.ndarray
    valid: np.ndarray
    output_names: tuple[str, ...]

    def __post_init__(self) -> None:
        counts = tuple(axis.count for axis in self.axes)
        if self.values.shape != counts + (len(self.output_names),) or self.valid.shape != counts:
            raise DesignError(f"table {self.name}: values {self.values.shape} / mask {self.valid.shape} do not "
                              f"match axes {counts} and {len(self.output_names)} outputs", self.name)

    def evaluate(self, *inputs) -> tuple[np.ndarray, np.ndarray]:
        """Float64 reference: (outputs (..., k), defined (...)) at the given input values."""
        counts = [axis.count for axis in self.axes]
        u = np.broadcast_arrays(*[axis_index(v, int(a.spacing == "log10"), float(a.coordinate(a.start)),
                                              float(a.coordinate(a.stop)), a.count)
                                  for v, a in zip(inputs, self.axes, strict=True)])
        cells = [np.clip(np.floor(np.nan_to_num(x, nan=0.0, posinf=n, neginf=0.0)), 0, n - 2).astype(np.int64)
                 for x, n in zip(u, counts, strict=True)]
        fracs = [np.clip(x - c, 0.0, 1.0) for x, c in zip(u, cells, strict=True)]
        defined = np.all([(x >= 0) & (x <= n - 1) for x, n in zip(u, counts, strict=True)], axis=0)
        result = np.zeros(u[0].shape + (len(self.output_names),))
        for corner in itertools.product((0, 1), repeat=len(counts)):
            index = tuple(c + bit for c, bit in zip(cells, corner, strict=True))
            weight = np.prod([f if bit else 1 - f for f, bit in zip(fracs, corner, strict=True)], axis=0)
            defined &= self.valid[index]
            result += weight[..., None] * np.nan_to_num(self.values[index])
        return result, defined


_TABLES: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def store_table(table: TableND) -> str:
    """Keep ``table``'s arrays for kernels (values flattened to (nodes, k), mask to (nodes,))."""
    values = np.ascontiguousarray(np.nan_to_num(table.values).reshape(-1, len(table.output_names)), np.float32)
    mask = np.ascontiguousarray(table.valid.reshape(-1), np.uint8)
    table_id = parameters_hash({"values": values, "mask": mask, "shape": list(table.valid.shape)})
    _TABLES.setdefault(table_id, (values, mask))
    return table_id


def _stored(table_id: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    if table_id not in _TABLES:
        raise DesignError(f"N-D table {table_id} is not loaded in this process", where,
                          "rebuild the translation with its model (wfab.translate(design, model))")
    return _TABLES[table_id]


def lookupnd(table: TableND, *inputs) -> Field:
    """Vector field of ``table``'s outputs at the input fields (undefined off the valid cells)."""
    if len(inputs) != len(table.axes):
        raise DesignError(f"table {table.name} has {len(table.axes)} axes, got {len(inputs)} inputs")
    ends = [float(axis.coordinate(end)) for axis in table.axes for end in (axis.start, axis.stop)]
    static = (store_table(table), len(table.output_names), "vec", (),
              tuple(int(a.spacing == "log10") for a in table.axes), tuple(a.count for a in table.axes))
    return Field(Node("lookupnd", static, ends, tuple(as_field(v).node for v in inputs), site="wfab"))


def _strides(counts: Sequence[int]) -> list[int]:
    return [int(np.prod(counts[d + 1:])) for d in range(len(counts))]


def _lower(lowering, node: Node, p: str, d: str, args: tuple):
    table_id, width, _, _, logs, counts = node.static
    values, mask = _stored(table_id, node.label())
    parts = [lowering.expression(child, p, d, args) for child in node.children]
    ends = lowering.load_params(node)
    lowering.add_import(TABLE_FUNCS)
    data = lowering.add_input(f"{table_id}:values", "wp.array2d(dtype=wp.float32)",
                              lambda device: device_array(values, device))
    valid = lowering.add_input(f"{table_id}:mask", "wp.array(dtype=wp.uint8)",
                               lambda device: device_array(mask, device))
    u, cell, frac, checks = [], [], [], [v for _, v in parts if v]
    for axis, ((value,), _) in enumerate(parts):
        low, high, count = ends[2 * axis], ends[2 * axis + 1], counts[axis]
        u.append(lowering.emit(f"table_axis_index({value}, {logs[axis]}, {low}, {high}, {count})"))
        cell.append(lowering.emit(f"table2d_cell({u[-1]}, {count})", "i"))
        frac.append(lowering.emit(f"wp.clamp({u[-1]} - float({cell[-1]}), 0.0, 1.0)"))
        checks.append(f"{u[-1]} >= 0.0 and {u[-1]} <= {float(count - 1)}")
    strides = _strides(counts)
    sums = ["0.0"] * width
    for corner in itertools.product((0, 1), repeat=len(counts)):
        flat = lowering.emit(" + ".join(f"({c} + {bit}) * {s}" for c, bit, s in zip(cell, corner, strides,
                                                                                 strict=True)), "i")
        weight = lowering.emit(" * ".join(f if bit else f"(1.0 - {f})" for f, bit in zip(frac, corner, strict=True)))
        checks.append(f"{valid}[{flat}] != wp.uint8(0)")
        sums = [lowering.emit(f"{s} + {weight} * {data}[{flat}, {k}]") for k, s in enumerate(sums)]
    return sums, lowering.emit(" and ".join(checks), "ok")


def _reference(reference, node: Node, p, d, args):
    table_id, width, _, _, logs, counts = node.static
    values, mask = _stored(table_id, node.label())
    parts = [reference.expression(child, p, d, args) for child in node.children]
    ends = node.params
    u = np.broadcast_arrays(*[axis_index(value, logs[a], ends[2 * a], ends[2 * a + 1], counts[a])
                              for a, ((value,), _) in enumerate(parts)])
    cells = [np.clip(np.floor(np.nan_to_num(x, nan=0.0, posinf=n, neginf=0.0)), 0, n - 2).astype(np.int64)
             for x, n in zip(u, counts, strict=True)]
    fracs = [np.clip(x - c, 0.0, 1.0) for x, c in zip(u, cells, strict=True)]
    defined = np.all([(x >= 0) & (x <= n - 1) for x, n in zip(u, counts, strict=True)], axis=0)
    for _, v in parts:
        defined = defined & v
    strides = _strides(counts)
    result = np.zeros(u[0].shape + (width,))
    for corner in itertools.product((0, 1), repeat=len(counts)):
        flat = sum((c + bit) * s for c, bit, s in zip(cells, corner, strides, strict=True))
        weight = np.prod([f if bit else 1 - f for f, bit in zip(fracs, corner, strict=True)], axis=0)
        defined = defined & mask[flat].astype(bool)
        result += weight[..., None] * values[flat].astype(np.float64)
    return [result[..., k] for k in range(width)], defined


register_expression_op("lookupnd", _lower, _reference)


class LookupNDModel(TranslationModel):
    """An N-D table model: ``(input_1, ..., input_N) -> output``; undefined outside valid cells.

    Args:
        name: Model name.
        table: The calibration table (axes, values, validity mask).
        inputs: One input key per table axis, in axis order.
        output: Output key; the table's outputs are its components (materials for fractions).
        **options: See :class:`~wfab.translation.model.TranslationModel`; ``ranges`` defaults to the axes.
    """

    def __init__(self, name: str, table: TableND, inputs: Sequence[str], output: str, **options):
        options.setdefault("ranges", {key: (a.start, a.stop) for key, a in zip(inputs, table.axes, strict=True)})
        options.setdefault("parameters", {"table": store_table(table)})
        super().__init__(name, tuple(inputs), (output,), **options)
        self.table = table

    def build(self, inputs: Mapping[str, Field]) -> dict[str, Field]:
        looked_up = lookupnd(self.table, *(inputs[key] for key in self.inputs))
        key = self.outputs[0]
        columns = [looked_up[k] for k in range(looked_up.width)]
        return {key: columns_to_output(key, columns, self.materials.get(key, ()))}
