"""The package's import graph: no circles, no private names used across modules, modules <= 600 lines.

Every ``import`` statement counts, at module level or inside functions (an import inside a function is
still a dependency; hiding a circle there is what this test forbids).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"wfab": ROOT / "wfab", "wfab.kernels": ROOT / "kernels", "wfab.compilers": ROOT / "compilers",
            "wfab.viewer": ROOT / "viewer"}
MAX_LINES = 600


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the four packages."""
    found = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            if "data" in path.relative_to(folder).parts:
                continue
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package modules ``module`` imports (a name imported from a package counts as its submodule)."""
    tree = ast.parse(path.read_text())
    edges = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            edges.update(alias.name for alias in node.names if alias.name in known)
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, path.name == "__init__.py", node)
            for alias in node.names:
                if f"{target}.{alias.name}" in known:
                    edges.add(f"{target}.{alias.name}")
                elif target in known:
                    edges.add(target)
    edges.discard(module)
    return edges


def package_of(module: str) -> str:
    return max((p for p in PACKAGES if module == p or module.startswith(p + ".")), key=len)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(name: str) -> list[str] | None:
        state[name] = 1
        stack.append(name)
        for nxt in sorted(graph.get(name, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[name] = 2
        return None

    for name in sorted(graph):
        if name not in state and (cycle := visit(name)):
            return cycle
    return None


def graph() -> dict[str, set[str]]:
    known = modules()
    # A package's __init__ re-exporting its modules is not a dependency of those modules on it.
    return {name: {e for e in imports_of(name, path, known) if not name.startswith(e + ".")}
            for name, path in known.items() if not path.name == "__init__.py"}


def test_no_import_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_private_names_across_modules():
    known = modules()
    offenders = []
    for module, path in known.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and _absolute(module, path.name == "__init__.py", node) in known:
                offenders += [f"{module}: {alias.name}" for alias in node.names
                              if alias.name.startswith("_") and not alias.name.startswith("__")]
    assert not offenders, offenders


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_modules_are_small(package):
    big = {name: n for name, path in modules().items() if package_of(name) == package
           and (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not big, big


# The stages of wfab/, bottom to top: a module may import its own stage and those below it, never one above.
LAYERS = (
    ("wfab.errors", "wfab.progress", "wfab.native_output", "wfab.start_up"),  # what every stage uses
    ("wfab.design",),       # the language: node graph, fields, attributes, primitives, geometry
    ("wfab.analysis",),     # what kernels and the oracle need to know of a design
    ("wfab.translation",),  # models, tables, resolver, calibration
    ("wfab.sampled",),      # volumes, image stacks and meshes as geometry and attributes
    ("wfab.lattices",),     # field-driven lattices (graded by translation tables)
    ("wfab.design_files",),  # design files of every kind: .py, .json, meshes, volumes
    ("wfab.cli", "wfab.__main__"),
)
# The language and its analysis are plain Python and numpy: no Warp code, no compiler, no viewer. The stages
# that lower their ops to Warp code (translation, sampled data, lattices) may use wfab.kernels.
WITHOUT_KERNELS = ("wfab.design", "wfab.analysis")
OUTSIDE = ("wfab.compilers", "wfab.viewer")
ALLOWED = {("wfab.sampled.sources", "wfab.compilers.shared.colour_icc")}  # colour-managed image stacks (ICC)


def layer_of(module: str) -> int | None:
    for index, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return index
    return None


def layer_offences() -> list[str]:
    offences = []
    for module, targets in graph().items():
        own = layer_of(module)
        for target in sorted(targets):
            if (module, target) in ALLOWED:
                continue
            other = layer_of(target)
            if own is not None and other is not None and other > own:
                offences.append(f"{module} -> {target} (a stage above)")
            elif own is not None and own < len(LAYERS) - 1 and target.startswith(OUTSIDE):
                offences.append(f"{module} -> {target} (compilers and the viewer build on wfab, not under it)")
            elif module.startswith(WITHOUT_KERNELS) and target.startswith("wfab.kernels"):
                offences.append(f"{module} -> {target} (the language does not depend on Warp code)")
            elif own is None and other == len(LAYERS) - 1:
                offences.append(f"{module} -> {target} (only the command line imports the command line)")
    return offences


def test_stages_import_only_downwards():
    assert not layer_offences(), "\n".join(layer_offences())


def test_every_wfab_module_belongs_to_a_stage():
    stray = [m for m in modules() if m.startswith("wfab.") and package_of(m) == "wfab" and m != "wfab"
             and layer_of(m) is None]
    assert not stray, f"modules of wfab/ outside the stages of LAYERS: {stray}"


def test_the_layer_rule_catches_an_upward_import(monkeypatch):
    real = graph()
    monkeypatch.setitem(globals(), "graph", lambda: {**real, "wfab.design.fields": {"wfab.translation.model"}})
    assert any("wfab.design.fields -> wfab.translation.model" in o for o in layer_offences())


def test_stage_packages_say_what_they_hold():
    for folder in sorted((ROOT / "wfab").iterdir()):
        if (folder / "__init__.py").exists():
            doc = ast.get_docstring(ast.parse((folder / "__init__.py").read_text()))
            assert doc and len(doc.split(".")[0]) > 20, f"{folder.name}/__init__.py needs a line saying what it holds"
