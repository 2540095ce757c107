"""Running compiles: the registry of targets (built-in and ``wfab.compilers`` entry points) and
:func:`compile_design` (``wfab.compile``). The contract a target implements is :mod:`wfab.compilers.contract`
(re-exported here).
"""

from __future__ import annotations

import importlib
from contextlib import nullcontext
from importlib.metadata import entry_points

from wfab.errors import PlanError

from .builtin import BUILTIN
from .contract import Compiler, Manifest, Plan, Progress, no_progress, register_compiler, registered

__all__ = ["Compiler", "Manifest", "Plan", "Progress", "compile_design", "compiler_names", "get_compiler",
           "no_progress", "register_compiler"]


def _load(name: str) -> None:
    """Register target ``name``: import its built-in module, or load its ``wfab.compilers`` entry point."""
    if name in registered():
        return
    if name in BUILTIN:
        importlib.import_module(BUILTIN[name])
        return
    for entry in entry_points(group="wfab.compilers"):
        if entry.name == name:
            register_compiler(entry.load())


def compiler_names() -> list[str]:
    """Every target: built-in, registered in this process and entry points (none of them imported)."""
    plugins = {entry.name for entry in entry_points(group="wfab.compilers")}
    return sorted({*BUILTIN, *registered(), *plugins})


def get_compiler(name: str) -> Compiler:
    """The compiler registered as ``name`` (its module imported on first use)."""
    _load(name)
    if name not in registered():
        raise PlanError(f"no compiler named {name!r}", hint=f"targets: {', '.join(compiler_names())}")
    return registered()[name]()


def compile_design(design, target: str, out, progress: Progress | None = None, workflow: str | None = None,
                   force: bool = False, client=None, cluster: str | None = None, resume: bool = False,
                   **options) -> Manifest:
    """Resolve, plan and run one compile: ``wfab.compile(design, target="inkjet", out=DIR, ...)``.

    ``out`` is checked first (:func:`wfab.compilers.staging.check_output_target`): an existing file or foreign
    folder is an error, and a previous wfab output is replaced only with ``force=True``. With ``client`` (a
    ``distributed.Client``) or ``cluster`` (``"local[:N]"`` or a scheduler address) the plan runs on a Dask
    cluster (:mod:`wfab.compilers.cluster`). Inkjet compiles in this process run z-range by z-range with
    records in a hidden staging folder (:mod:`wfab.compilers.cluster.local`); ``resume`` continues a job,
    local or cluster, from the records an interrupted run left, to the same bytes.

    Before planning, :func:`wfab.compilers.shared.design_checks.check_design` refuses a design that holds
    nothing (``allow_empty=True`` writes it anyway) and a mesh that is open and encloses no volume
    (``allow_open_mesh=True``); what it only warns about ends in the manifest's ``notes``.
    """
    if resume and target != "inkjet":
        raise PlanError(f"resume applies to inkjet compiles, not {target!r}", "--resume",
                        "compile this target without --resume")
    from wfab.compilers.shared.design_checks import check_design
    from wfab.compilers.staging import check_output_target
    from wfab.design_files import check_graph

    check_graph(design)
    compiler = get_compiler(target)
    allow_empty, allow_open_mesh = options.pop("allow_empty", False), options.pop("allow_open_mesh", False)
    opts = compiler.make_options(**options)
    out = check_output_target(out, force)
    design_warnings = check_design(design, allow_empty, allow_open_mesh)
    resolved = compiler.resolve(design, opts, workflow)
    plan = compiler.plan(resolved, opts, out=out)
    manifest = _run_plan(compiler, target, plan, out, progress or no_progress, client, cluster, force, resume)
    notes = manifest.data.setdefault("notes", [])
    notes.extend(f"warning: {message}" for message in design_warnings if f"warning: {message}" not in notes)
    return manifest


def _run_plan(compiler, target: str, plan, out, progress, client, cluster, force: bool, resume: bool) -> Manifest:
    if client is not None or cluster is not None:
        from wfab.compilers.cluster import run_on_cluster

        return run_on_cluster(plan, out, progress, client, cluster, force, resume)
    if target == "inkjet":
        from wfab.compilers.cluster.local import run_locally

        return run_locally(plan, out, progress, force, resume)
    from wfab.compilers.staging import replacing_allowed

    with replacing_allowed(out) if force else nullcontext():
        return compiler.run(plan, out, progress)
