"""The compiler contract shared by every fabrication target (what a target module imports).

A compiler declares the attributes it requires, validates a :class:`Plan` before any heavy work, runs slab
by slab reporting ``progress(stage, fraction)``, writes into a temporary sibling of the output that is
renamed when complete, and returns a :class:`Manifest`. A target registers itself with
:func:`register_compiler`; :mod:`wfab.compilers.base` finds the built-in ones and third-party ones
(the ``wfab.compilers`` entry-point group) and runs compiles.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from wfab.errors import PlanError
from wfab.translation.resolver import resolve_for

Progress = Callable[[str, float], None]


def no_progress(stage: str, fraction: float) -> None:
    """A progress callback that ignores everything."""


@dataclass
class Plan:
    """Everything a compiler decided before running: validated, cheap to build, printable."""

    compiler: str
    design: Any
    options: Any
    details: dict[str, Any] = field(default_factory=dict)


@dataclass
class Manifest:
    """What a compile wrote: files, grid, materials, counts, seed, timings and fidelity report."""

    target: str
    out: str
    files: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"target": self.target, "out": self.out, "files": self.files, **self.data}

    def write(self, path: Path) -> Path:
        path.write_text(json.dumps(self.to_dict(), indent=2, default=_json_default))
        return path


def _json_default(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    return str(value)


class Compiler:
    """Base class: subclasses set ``name``, ``requires``, ``Options`` and implement plan/run."""

    name: ClassVar[str] = ""
    requires: ClassVar[frozenset[str]] = frozenset()
    Options: ClassVar[type] = object
    description: ClassVar[str] = ""

    def required_attributes(self, design, options) -> set[str]:
        """Attributes the resolver must supply for this design and these options."""
        return set(self.requires)

    def resolve(self, design, options, workflow: str | None = None):
        """The design wrapped with the translation chains that supply :meth:`required_attributes`."""
        return resolve_for(design, self.required_attributes(design, options), workflow)

    def plan(self, design, options, out: Path | None = None) -> Plan:
        raise NotImplementedError

    def run(self, plan: Plan, out: Path, progress: Progress | None = None) -> Manifest:
        raise NotImplementedError

    def make_options(self, **values) -> Any:
        """Build ``Options`` from keywords, with a clear error for unknown or bad ones."""
        known = {f.name for f in dataclasses.fields(self.Options)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise PlanError(f"unknown option(s) {unknown} for target {self.name!r}",
                            hint=f"options: {', '.join(sorted(known))}")
        for option in dataclasses.fields(self.Options):
            kind = str(option.type).replace(" ", "")
            value = values.get(option.name)
            if kind in ("bool", "bool|None") and option.name in values and not isinstance(value, bool) \
                    and not (value is None and kind == "bool|None"):
                raise PlanError(f"option {option.name!r} of target {self.name!r} is {value!r}, not true or false",
                                option.name, f"pass {option.name}=true or {option.name}=false")
        return self.Options(**values)


_REGISTRY: dict[str, type[Compiler]] = {}


def register_compiler(cls: type[Compiler]) -> type[Compiler]:
    """Class decorator: make a compiler available by its ``name``."""
    _REGISTRY[cls.name] = cls
    return cls


def registered() -> dict[str, type[Compiler]]:
    """The compilers registered so far, by name."""
    return _REGISTRY
