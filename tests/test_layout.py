"""The shape of the house: the core env stands alone, and no private name crosses modules.

The core is ``mjdrive`` minus the trainer (``mjdrive.train``) and the analysis tools
(``mjdrive.analysis``): it must install and import without torch, like dm_control never
imports its agents. Checked twice: statically (every ``import`` in every core file, also
the ones inside functions) and at run time (what importing the core really loads). The
analysis tools stand on the core too: they never import the trainer (evaluation and policy
loading come from :mod:`mjdrive.evaluation`).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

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
        "import sys, mjdrive, mjdrive.suite, mjdrive.gym, mjdrive.track, mjdrive.render, "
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
