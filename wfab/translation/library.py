"""The translation-model library: a registry by name (the resolver's graph edges), and ``wfab models``.

Built-ins (``wfab.translation.builtin``) are registered on first use. A user model takes a few lines::

    @wf.models.model(inputs=["shore_hardness:scalar"], outputs=["infill_density:scalar"],
                     tags=["my-printer"], ranges={"shore_hardness:scalar": (40, 95)})
    def shore_to_infill(shore):
        return 20 + (shore - 40) * 1.2

or ``wf.models.register(ExpressionModel(...))`` / ``Lookup1DModel(...)`` / ``Lookup2DModel(...)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from wfab.errors import DesignError
from wfab.translation.builtin import builtin_models
from wfab.translation.kinds import ExpressionModel, Lookup1DModel, Lookup2DModel
from wfab.translation.model import Key, TranslationModel, set_model_finder

_REGISTRY: dict[str, TranslationModel] = {}
_BUILTINS_LOADED = False


def _ensure_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        for item in builtin_models():
            _REGISTRY.setdefault(item.name, item)


def register(model: TranslationModel, replace: bool = False) -> TranslationModel:
    """Add ``model`` to the library (``replace=True`` to swap a model of the same name, e.g. a new
    calibration); returns it."""
    _ensure_builtins()
    if not isinstance(model, TranslationModel):
        raise DesignError(f"cannot register {type(model).__name__} as a translation model",
                          hint="build an ExpressionModel, Lookup1DModel or Lookup2DModel")
    if model.name in _REGISTRY and not replace and _REGISTRY[model.name] is not model:
        raise DesignError(f"a translation model named {model.name!r} is already registered",
                          hint="pick another name or pass replace=True")
    _REGISTRY[model.name] = model
    return model


def unregister(name: str) -> None:
    """Remove a model from the library (no error if absent)."""
    _ensure_builtins()
    _REGISTRY.pop(name, None)


def find(name: str) -> TranslationModel | None:
    """The model named ``name``, or None."""
    _ensure_builtins()
    return _REGISTRY.get(name)


def get(name: str) -> TranslationModel:
    """The model named ``name``.

    Raises:
        DesignError: No such model (the message lists the registered names).
    """
    found = find(name)
    if found is None:
        raise DesignError(f"no translation model named {name!r}", hint=f"registered: {', '.join(sorted(_REGISTRY))}")
    return found


def registered() -> list[TranslationModel]:
    """Every registered model, sorted by name."""
    _ensure_builtins()
    return [_REGISTRY[name] for name in sorted(_REGISTRY)]


def model(*, inputs: Sequence[Key], outputs: Sequence[Key], tags: Sequence[str] = (), cost: float = 1.0,
          name: str | None = None, version: int = 1, ranges: Mapping[Key, tuple[float, float]] | None = None,
          policy: str = "clamp", materials: Mapping[Key, Sequence[str]] | None = None,
          parameters: object = None, description: str = "") -> Callable[[Callable], ExpressionModel]:
    """Decorator: register a Python function of the input fields as an :class:`ExpressionModel`."""
    def wrap(function: Callable) -> ExpressionModel:
        built = ExpressionModel(name or function.__name__, inputs, outputs, function, version=version,
                                parameters=parameters, tags=tags, cost=cost, ranges=ranges, policy=policy,
                                materials=materials, description=description or (function.__doc__ or "").strip())
        return register(built)
    return wrap


def _range_text(item: TranslationModel) -> str:
    parts = [f"{key.split(':')[0]} {low:g}..{high:g}" for key, (low, high) in item.ranges.items()]
    return "; ".join(parts) or "-"


def format_models() -> str:
    """The library as a table: name@version, inputs -> outputs, tags, ranges (policy), cost."""
    rows = [("model", "inputs -> outputs", "tags", "range (policy)", "cost")]
    for item in registered():
        rows.append((item.label, item.describe(), ",".join(item.tags) or "-",
                     f"{_range_text(item)} ({item.policy})", f"{item.cost:g}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
                     for row in rows)


__all__ = ["ExpressionModel", "Lookup1DModel", "Lookup2DModel", "TranslationModel", "find", "format_models", "get",
           "model", "register", "registered", "unregister"]


set_model_finder(find)
