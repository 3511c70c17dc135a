"""The shape of the house: the core env stands alone, and no private name crosses modules.

The core is ``mjdrive`` minus the trainer (``mjdrive.train``) and the analysis tools
(``mjdrive.analysis``): it must install and import without torch, like dm_control never
imports its agents. Checked three times: statically (every ``import`` in every core file, also
the ones inside functions), by import-linter's contracts (pyproject.toml's
``[tool.importlinter]``, which also follow indirect imports: ``python .ci/lint_imports.py``)
and at run time (what importing the core really loads). The analysis tools stand on the core
too: they never import the trainer (evaluation and policy loading come from
:mod:`mjdrive.evaluation`). No module imports another's private (``_x``) names or reads
another's private attributes (``obj._x``).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require_module

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "mjdrive"
#: Never imported by the core, not even lazily.
FORBIDDEN_IN_CORE = ("torch", "tensorboard", "mjdrive.train", "stable_baselines3", "ray")
#: Python packages the import of the core must not load.
NOT_LOADED_BY_CORE = ("torch", "mjdrive.train", "mjdrive.analysis", "matplotlib", "tensorboard")


#: Never imported by the analysis tools, not even lazily.
FORBIDDEN_IN_ANALYSIS = ("mjdrive.train",)


def _core_files() -> list[Path]:
    return sorted(p for p in CORE.rglob("*.py") if "analysis" not in p.relative_to(CORE).parts)


def _analysis_files() -> list[Path]:
    return sorted((CORE / "analysis").rglob("*.py"))


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """``(module, imported names, line)`` of every import statement in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    if path.is_relative_to(CORE):
        package = ".".join(("mjdrive", *path.relative_to(CORE).parent.parts))
    elif path.is_relative_to(ROOT / "train"):
        package = ".".join(("mjdrive", "train", *path.relative_to(ROOT / "train").parent.parts))
    else:
        package = path.parent.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:  # relative: resolve against the file's package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, module] if module else base)
            out.append((module, [a.name for a in node.names], node.lineno))
    return out


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_core_module_never_imports_the_trainer_or_torch(path):
    bad = [
        f"line {line}: {module}"
        for module, _, line in _imports(path)
        if any(module == f or module.startswith(f + ".") for f in FORBIDDEN_IN_CORE)
    ]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}; the core must stand alone"


@pytest.mark.parametrize("path", _analysis_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_analysis_module_never_imports_the_trainer(path):
    bad = [
        f"line {line}: {module}"
        for module, _, line in _imports(path)
        if any(module == f or module.startswith(f + ".") for f in FORBIDDEN_IN_ANALYSIS)
    ]
    assert not bad, (
        f"{path.relative_to(ROOT)} imports {bad}; analysis evaluates through mjdrive.evaluation"
    )


def test_the_evaluation_module_is_core_and_imports_no_torch():
    path = CORE / "evaluation.py"
    assert path in _core_files()
    modules = [module for module, _, _ in _imports(path)]
    assert not [m for m in modules if m.split(".")[0] == "torch"], modules


def _project_files() -> list[Path]:
    dirs = [ROOT / "mjdrive", ROOT / "train", ROOT / "benchmarks", ROOT / "scripts"]
    return sorted(p for d in dirs if d.exists() for p in d.rglob("*.py"))


def test_no_private_name_is_imported_across_modules():
    bad = []
    for path in _project_files():
        for module, names, line in _imports(path):
            if not module.startswith("mjdrive"):
                continue
            for name in names:
                if name.startswith("_") and not name.startswith("__"):
                    bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}.{name}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_importing_the_core_loads_neither_torch_nor_the_trainer():
    code = (
        "import sys, mjdrive, mjdrive.suite, mjdrive.gym_env, mjdrive.centerline, mjdrive.render, "
        "mjdrive.car, mjdrive.run_folder, mjdrive.scene, mjdrive.controllers, "
        "mjdrive.evaluation, mjdrive.pretrained\n"
        "mjdrive.evaluation.load_policy('pretrained:paper-dynamic')\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {NOT_LOADED_BY_CORE!r} "
        f"or any(m == p or m.startswith(p + '.') for p in {NOT_LOADED_BY_CORE!r}))\n"
        "print(bad)\n"
        "assert not bad, bad\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_import_linter_contracts_hold():
    """pyproject.toml's import-linter contracts, run on the installed layout (mjdrive.train
    inside mjdrive) by ``.ci/lint_imports.py``, as CI and pre-commit run them."""
    require_module("importlinter")
    proc = subprocess.run(
        [sys.executable, str(ROOT / ".ci" / "lint_imports.py")],
        capture_output=True,
        text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "0 broken" in out, out


#: ``obj._x`` reads of private attributes that belong to no module of ours, each with why:
#: the expression as ``ast.unparse`` writes it -> the files (relative to the root) that may use it.
EXTERNAL_PRIVATES = {
    # torch's foreach kernels (no public name): the Polyak target update in one call per list
    "torch._foreach_mul_": {"train/agent/learner.py"},
    "torch._foreach_add_": {"train/agent/learner.py"},
    # argparse keeps a parser's options only in _actions; for "did you mean" hints
    "parser._actions": {"train/study/options.py"},
}


def _private_attribute_uses(path: Path) -> list[tuple[str, int]]:
    """``(expression, line)`` of each ``obj._x`` (and ``getattr(obj, "_x")``) in ``path`` whose
    ``_x`` is not defined in that file, where ``obj`` is not ``self``, ``cls`` or ``super()``.

    "Defined in that file": a function, class or name ``_x`` or an assignment to
    ``anything._x`` there, so a class that reads ``other._x`` of its own kind passes.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    own = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            own.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            own.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            own.add(node.attr)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            obj, attr = node.value, node.attr
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("getattr", "hasattr", "setattr", "delattr")
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
        ):
            obj, attr = node.args[0], node.args[1].value
        else:
            continue
        if not attr.startswith("_") or attr.startswith("__") or attr in own:
            continue
        if isinstance(obj, ast.Name) and obj.id in ("self", "cls"):
            continue
        if isinstance(obj, ast.Call) and isinstance(obj.func, ast.Name) and obj.func.id == "super":
            continue  # an override calling the base class's hook
        out.append((f"{ast.unparse(obj)}.{attr}", node.lineno))
    return out


def test_no_private_attribute_is_read_across_modules():
    bad, used = [], set()
    for path in sorted([*CORE.rglob("*.py"), *(ROOT / "train").rglob("*.py")]):
        rel = str(path.relative_to(ROOT))
        for expr, line in _private_attribute_uses(path):
            if rel in EXTERNAL_PRIVATES.get(expr, ()):
                used.add(expr)
            else:
                bad.append(f"{rel}:{line}: {expr}")
    assert not bad, (
        "private attributes of another module read (give the owner a public name, or list a "
        "third-party one in EXTERNAL_PRIVATES with the reason):\n" + "\n".join(bad)
    )
    assert used == set(EXTERNAL_PRIVATES), (
        f"stale EXTERNAL_PRIVATES: {set(EXTERNAL_PRIVATES) - used}"
    )


def test_the_private_attribute_scan_catches_a_cross_module_read(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "def f(env, job):\n"
        "    job._mine = 1\n"
        "    return env.physics._wall_mask, getattr(env, '_step_limit'), job._mine, super()._x\n",
        encoding="utf-8",
    )
    assert [e for e, _ in _private_attribute_uses(probe)] == [
        "env.physics._wall_mask",
        "env._step_limit",
    ]


#: Import cycles that stay, each with why. An entry is the cycle's modules, sorted.
KNOWN_CYCLES: dict[tuple[str, ...], str] = {
    # none today; an entry names the cycle's modules (sorted) and why it stays
}


def _is_skipped_block(node: ast.If) -> bool:
    """``if TYPE_CHECKING:`` (never runs) and ``if __name__ == "__main__":`` (runs in the
    module ``__main__``, after the file has been imported, never during an import)."""
    test = node.test
    if isinstance(test, ast.Name | ast.Attribute):
        return ast.unparse(test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
    return ast.unparse(test) in ("__name__ == '__main__'", "'__main__' == __name__")


def _module_names(roots: dict[Path, str]) -> dict[str, Path]:
    """``{dotted module name: file}`` of the ``.py`` files under each root (root -> its name)."""
    out = {}
    for root, name in roots.items():
        for path in sorted(root.rglob("*.py")):
            parts = [*name.split("."), *path.relative_to(root).with_suffix("").parts]
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _import_graph(roots: dict[Path, str]) -> dict[str, dict[str, int]]:
    """``{module: {module it imports: line}}`` among the modules under ``roots``.

    Every ``import`` counts, at module level or inside a function or class, except those in
    the blocks of :func:`_is_skipped_block`. ``from pkg import sub`` imports the module
    ``pkg.sub`` when there is one, else ``pkg``; an import of a module outside ``roots`` is
    left out.
    """
    modules = _module_names(roots)

    def known(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, dict[str, int]] = {}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        edges: dict[str, int] = {}
        todo = list(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)).body)
        while todo:
            node = todo.pop()
            if isinstance(node, ast.If) and _is_skipped_block(node):
                todo += node.orelse
                continue
            targets: list[str | None] = []
            if isinstance(node, ast.Import):
                targets = [known(a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                targets = [known(f"{base}.{a.name}") or known(base) for a in node.names]
            for target in targets:
                if target is not None and target != module:
                    edges.setdefault(target, node.lineno)
            todo += ast.iter_child_nodes(node)
        graph[module] = edges
    return graph


def _import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle ``[a, b, ..., a]`` of each strongly connected group of modules (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    cycles = []
    for group in groups:  # the shortest way from the group's first module back to it
        start, members = group[0], set(group)
        paths, frontier, cycle = {start: [start]}, [start], None
        while cycle is None and frontier:
            nxt = []
            for v in frontier:
                if start in graph[v]:
                    cycle = [*paths[v], start]
                    break
                for w in sorted(set(graph[v]) & members - set(paths)):
                    paths[w] = [*paths[v], w]
                    nxt.append(w)
            frontier = nxt
        cycles.append(cycle or group)
    return cycles


def _describe(cycle: list[str], graph: dict[str, dict[str, int]]) -> str:
    return " -> ".join(
        [f"{a} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:], strict=False)] + [cycle[-1]]
    )


def test_no_module_imports_itself_through_others():
    """No import cycle among the modules of mjdrive/ and train/ (as installed: mjdrive.train),
    function-level imports included: the CLI imports the library, never the reverse."""
    graph = _import_graph({CORE: "mjdrive", ROOT / "train": "mjdrive.train"})
    cycles = _import_cycles(graph)
    found = {tuple(sorted(set(c))) for c in cycles}
    bad = [_describe(c, graph) for c in cycles if tuple(sorted(set(c))) not in KNOWN_CYCLES]
    assert not bad, (
        "import cycles (move the shared piece to the module it belongs in):\n" + "\n".join(bad)
    )
    assert found >= set(KNOWN_CYCLES), f"stale KNOWN_CYCLES: {set(KNOWN_CYCLES) - found}"


def test_the_cycle_scan_catches_a_function_level_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "lib.py").write_text("def f():\n    from pkg import cli\n", encoding="utf-8")
    (pkg / "cli.py").write_text(
        "from typing import TYPE_CHECKING\nfrom .lib import f\nif TYPE_CHECKING:\n"
        "    from . import tool\n",
        encoding="utf-8",
    )
    (pkg / "tool.py").write_text(
        "import pkg.lib\nif __name__ == '__main__':\n    from pkg.cli import f\n",
        encoding="utf-8",
    )
    graph = _import_graph({pkg: "pkg"})
    assert graph["pkg.tool"] == {"pkg.lib": 1}  # neither block counts
    assert _import_cycles(graph) == [["pkg.cli", "pkg.lib", "pkg.cli"]]
    assert _describe(["pkg.cli", "pkg.lib", "pkg.cli"], graph) == (
        "pkg.cli (line 2) -> pkg.lib (line 2) -> pkg.cli"
    )
