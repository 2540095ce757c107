"""Kinds of translation models: expressions, 1-D and 2-D lookup tables.

* :class:`ExpressionModel`: a Python function over the input fields (wf operators and functions), traced
  into the IR, so its Warp code and numpy reference come from the field machinery.
* :class:`Lookup1DModel`: a :class:`~wfab.translation.calibration.tables.Table1D` (linear or step, one or several
  output columns) on one scalar input.
* :class:`Lookup2DModel`: a :class:`~wfab.translation.calibration.tables.Table2D` (linear or log10 axes, per-cell
  validity mask) on two scalar inputs; its arrays are kernel inputs, not code.

Range policies (``error`` | ``clamp`` | ``undefined``) apply to each input's calibrated range.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from wfab.design.fields import Field, as_field, fractions, vector
from wfab.errors import DesignError
from wfab.translation.model import Key, TranslationModel, split_key

from .calibration.table_files import table1d_to_json
from .calibration.tables import Table1D, Table2D
from .table_ops import lookup1d, lookup2d, store_table2d

ReferenceFn = Callable[[Mapping[Key, np.ndarray]], tuple[dict, np.ndarray]]


class ExpressionModel(TranslationModel):
    """A model written as a Python function of the input fields.

    Args:
        name: Model name.
        inputs: Input keys; the function receives one field per input, in this order.
        outputs: Output keys; the function returns one field, a tuple (in output order) or a dict.
        function: ``f(*fields) -> Field | tuple | dict``.
        reference: Optional independent float64 reference ``f({key: array}) -> ({key: array}, defined)``.
        **options: See :class:`~wfab.translation.model.TranslationModel`.
    """

    def __init__(self, name: str, inputs: Sequence[Key], outputs: Sequence[Key], function: Callable,
                 reference: ReferenceFn | None = None, **options):
        super().__init__(name, inputs, outputs, **options)
        self.function, self._reference = function, reference

    def build(self, inputs: Mapping[Key, Field]) -> dict[Key, Field]:
        result = self.function(*(inputs[key] for key in self.inputs))
        if isinstance(result, Mapping):
            return {key: as_field(value) for key, value in result.items()}
        if not isinstance(result, tuple):
            result = (result,)
        if len(result) != len(self.outputs):
            raise DesignError(f"model {self.name} returned {len(result)} outputs for {len(self.outputs)} keys",
                              hint="return one field per output key, in order")
        return {key: as_field(value) for key, value in zip(self.outputs, result, strict=True)}

    def reference(self, inputs):
        return self._reference(inputs) if self._reference else super().reference(inputs)


def columns_to_output(key: Key, columns: list[Field], materials: Sequence[str]) -> Field:
    """Combine table columns into one output of ``key``'s type."""
    type_ = split_key(key)[1]
    if type_ == "fractions":
        if len(materials) != len(columns):
            raise DesignError(f"{len(columns)} table columns for materials {tuple(materials)}", key)
        return fractions(**dict(zip(materials, columns, strict=True)))
    if type_ == "scalar":
        if len(columns) != 1:
            raise DesignError(f"scalar output {key!r} from {len(columns)} table columns", key)
        return columns[0]
    return vector(*columns)


class Lookup1DModel(TranslationModel):
    """A 1-D table model: ``input -> outputs``; table columns map to outputs in order.

    Args:
        name: Model name.
        table: The calibration table.
        input: Input key (scalar).
        outputs: Output keys; each takes as many columns as its width (all columns for a single output).
        post: Optional ``f(column fields) -> {key: Field}`` replacing the default column mapping.
        reference: Optional independent float64 reference.
        **options: See :class:`~wfab.translation.model.TranslationModel`; ``ranges`` defaults to the table's
            x range and ``policy`` to the table's ``out_of_range``.
    """

    def __init__(self, name: str, table: Table1D, input: Key, outputs: Sequence[Key], *,
                 post: Callable | None = None, reference: ReferenceFn | None = None, **options):
        options.setdefault("ranges", {input: table.x_range})
        options.setdefault("policy", table.out_of_range)
        options.setdefault("parameters", table1d_to_json(table))
        options.setdefault("units", {input: table.x_units})
        super().__init__(name, (input,), outputs, **options)
        self.table, self.post, self._reference = table, post, reference

    def build(self, inputs: Mapping[Key, Field]) -> dict[Key, Field]:
        value = inputs[self.inputs[0]]
        count = 1 if self.table.y.ndim == 1 else self.table.y.shape[1]
        columns = [lookup1d(self.table, value, column) for column in range(count)]
        if self.post is not None:
            return dict(self.post(columns))
        if len(self.outputs) == 1:
            key = self.outputs[0]
            return {key: columns_to_output(key, columns, self.materials.get(key, ()))}
        if len(self.outputs) != count:
            raise DesignError(f"{count} table columns for outputs {self.outputs}", self.name,
                              "pass post=... to map columns to outputs")
        return dict(zip(self.outputs, columns, strict=True))

    def reference(self, inputs):
        return self._reference(inputs) if self._reference else super().reference(inputs)


class Lookup2DModel(TranslationModel):
    """A 2-D table model: ``(x input, y input) -> output``; undefined outside valid cells.

    Args:
        name: Model name.
        table: The calibration table (axes, values, validity mask).
        inputs: ``(x key, y key)`` for the table's x and y axes.
        output: Output key; the table's outputs are its components (materials for fractions).
        reference: Optional independent float64 reference.
        check: Optional diagnosis ``f({key: array}, points)`` raising OutOfRangeError (e.g. naming the
            nearest reachable value); default: axis ranges, then the cell mask.
        **options: See :class:`~wfab.translation.model.TranslationModel`; ``ranges`` defaults to the axes.
    """

    def __init__(self, name: str, table: Table2D, inputs: Sequence[Key], output: Key, *,
                 reference: ReferenceFn | None = None, check: Callable | None = None, **options):
        axes = (table.x_axis, table.y_axis)
        options.setdefault("ranges", {key: (axis.start, axis.stop) for key, axis in zip(inputs, axes, strict=True)})
        options.setdefault("parameters", {"table": store_table2d(table)})
        options.setdefault("units", {key: axis.units for key, axis in zip(inputs, axes, strict=True)})
        super().__init__(name, inputs, (output,), **options)
        self.table, self._reference, self._check = table, reference, check

    def build(self, inputs: Mapping[Key, Field]) -> dict[Key, Field]:
        looked_up = lookup2d(self.table, inputs[self.inputs[0]], inputs[self.inputs[1]])
        key = self.outputs[0]
        columns = [looked_up[k] for k in range(looked_up.width)]
        return {key: columns_to_output(key, columns, self.materials.get(key, ()))}

    def reference(self, inputs):
        return self._reference(inputs) if self._reference else super().reference(inputs)

    def check(self, inputs, points=None) -> None:
        super().check(inputs, points)
        if self._check is not None:
            self._check(inputs, points)
            return
        _, defined = self.table.evaluate(inputs[self.inputs[0]], inputs[self.inputs[1]])
        if not np.all(defined):
            from wfab.errors import OutOfRangeError

            from .calibration.model_info import describe_location

            index = int(np.flatnonzero(~defined)[0])
            values = ", ".join(f"{split_key(k)[0]} {np.ravel(inputs[k])[index]:g}" for k in self.inputs)
            raise OutOfRangeError(f"({values}) lies in an invalid cell of table {self.table.name}",
                                  f"{self.cache_id}, {describe_location(index, None, points)}",
                                  "request a reachable combination, or use policy 'undefined'")
