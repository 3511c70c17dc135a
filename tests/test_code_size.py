"""Issue #33 item 4: no module over 400 lines in the analysis tools, the policies, the study
and the training config, and no function over 80 lines there unless its docstring gives the
reason ("Why one function"). A module has no such way out: split it.

``python tests/test_code_size.py`` prints every function (with or without a reason) and every
module over the limits.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("mjdrive", "train")
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 400


def _modules() -> list[Path]:
    return sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py"))


def long_functions() -> list[tuple[str, int, bool]]:
    """``(path:qualified name, lines, has its reason)`` of every function over the limit."""
    found = []
    for path in _modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))

        def visit(node: ast.AST, prefix: str, path: Path = path) -> None:
            for child in ast.iter_child_nodes(node):
                name = prefix
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = f"{prefix}{child.name}."
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = child.end_lineno - child.lineno + 1
                    if lines > MAX_FUNCTION_LINES:
                        doc = ast.get_docstring(child) or ""
                        where = f"{path.relative_to(ROOT)}:{name[:-1]}"
                        found.append((where, lines, "Why one function" in doc))
                visit(child, name)

        visit(tree, "")
    return found


def long_modules() -> list[tuple[str, int]]:
    """``(path, lines)`` of every module over the limit."""
    found = []
    for path in _modules():
        lines = path.read_text(encoding="utf-8").count("\n")
        if lines > MAX_MODULE_LINES:
            found.append((str(path.relative_to(ROOT)), lines))
    return found


def test_no_long_function_without_its_reason():
    missing = [f"{w} ({n} lines)" for w, n, why in long_functions() if not why]
    assert not missing, (
        f"functions over {MAX_FUNCTION_LINES} lines: split them, or say in the docstring "
        f"'Why one function: ...': {missing}"
    )


def test_no_long_module():
    long = [f"{w} ({n} lines)" for w, n in long_modules()]
    assert not long, (
        f"modules over {MAX_MODULE_LINES} lines: split them into cohesive modules (a reason in "
        f"the docstring does not exempt a module): {long}"
    )


def test_the_check_sees_a_long_function(tmp_path, monkeypatch):
    """The scan finds a function of 81 lines and a reason in its docstring."""
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(
        f"def long():\n{body}\n\n\ndef reasoned():\n    '''Why one function: a test.'''\n{body}\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "FOLDERS", ("pkg",))
    assert long_functions() == [("pkg/m.py:long", 81, False), ("pkg/m.py:reasoned", 82, True)]


def test_the_check_sees_a_long_module_even_with_a_reason(tmp_path, monkeypatch):
    """A module of 401 lines is over the limit, "Why one module" in its docstring or not; one
    of 400 lines is not."""
    (tmp_path / "pkg").mkdir()
    reason = '"""Why one module: a test."""\n'
    (tmp_path / "pkg" / "a.py").write_text(reason + "x = 0\n" * 400)
    (tmp_path / "pkg" / "b.py").write_text("x = 0\n" * 400)
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "FOLDERS", ("pkg",))
    assert long_modules() == [("pkg/a.py", 401)]


if __name__ == "__main__":
    print("functions over the limit:")
    for where, n, why in sorted(long_functions(), key=lambda r: -r[1]):
        print(f"  {n:4d}  {where}{'  (reason given)' if why else ''}")
    print("modules over the limit:")
    for where, n in sorted(long_modules(), key=lambda r: -r[1]):
        print(f"  {n:4d}  {where}")
