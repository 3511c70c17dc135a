"""The docs site (mkdocs.yml, docs_hooks/site.py, docs/api/): no page left out of it.

The fast tests read mkdocs.yml as text (it holds a ``!!python`` tag that a safe YAML loader
refuses, and mkdocs is in the ``docs`` extra, which the default test run may not have): every
page under docs/ is in the nav or matched by ``not_in_nav`` / ``exclude_docs``, every nav
entry exists, and every ``::: identifier`` of the API pages names a module
(or a name in one) that the package installs. The slow test builds the
site with ``mkdocs build --strict`` (a dangling link, anchor or bad docstring fails it).
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require_module

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CONFIG = ROOT / "mkdocs.yml"
_TOP_KEY = re.compile(r"^([A-Za-z_][\w-]*):(.*)$")


def _hook():
    spec = importlib.util.spec_from_file_location("_docs_site_hook", ROOT / "docs_hooks/site.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _section(key: str) -> list[str]:
    """The lines of the top-level ``key`` of mkdocs.yml (its value's first line included)."""
    lines, inside = [], False
    for line in CONFIG.read_text("utf-8").splitlines():
        top = _TOP_KEY.match(line)
        if top:
            inside = top.group(1) == key
            if inside:
                lines.append(top.group(2))
            continue
        if inside:
            lines.append(line)
    return lines


def _nav() -> list[str]:
    paths = []
    for line in _section("nav"):
        m = re.match(r"^\s*-\s+(?:[^:]+:\s+)?(\S+\.md)\s*$", line)
        if m:
            paths.append(m.group(1))
        else:
            assert not line.strip().endswith(".md"), f"mkdocs.yml nav: cannot read {line!r}"
    return paths


def _patterns(key: str) -> list[str]:
    lines = _section(key)
    if not lines:
        return []
    assert lines[0].strip() == "|", f"mkdocs.yml: write {key} as a block (`{key}: |`)"
    return [s.strip() for s in lines[1:] if s.strip() and not s.strip().startswith("#")]


def _matches(pattern: str, path: str) -> bool:
    """A gitignore pattern (as mkdocs reads not_in_nav / exclude_docs) against a docs path."""
    anchored = pattern.startswith("/") or "/" in pattern.rstrip("/")
    body = pattern.lstrip("/")
    regex = ""
    for part in re.split(r"(\*\*/|\*\*|\*|\?)", body):
        regex += {"**/": "(?:.*/)?", "**": ".*", "*": "[^/]*", "?": "[^/]"}.get(
            part, re.escape(part)
        )
    if body.endswith("/"):
        regex += ".*"
    prefix = "" if anchored else "(?:.*/)?"
    return re.fullmatch(prefix + regex, path) is not None


def _pages() -> list[str]:
    return sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))


def test_every_page_is_in_the_nav_or_deliberately_left_out():
    nav = _nav()
    left_out = _patterns("not_in_nav") + _patterns("exclude_docs")
    assert len(nav) > 20 and "index.md" in nav and "api/index.md" in nav
    assert len(nav) == len(set(nav)), "a page is in the nav twice"
    missing = [p for p in _pages() if p not in nav and not any(_matches(x, p) for x in left_out)]
    assert not missing, f"add these pages to mkdocs.yml's nav (or to not_in_nav): {missing}"
    # The notebook's dated pages are listed one by one, not left out by a pattern.
    notebook = [p for p in _pages() if p.startswith("notebook/")]
    assert notebook and all(p in nav for p in notebook)


def test_every_nav_entry_exists():
    generated = _hook().GENERATED  # site page -> the repository file it is made from
    for page in _nav():
        source = ROOT / generated[page] if page in generated else DOCS / page
        assert source.is_file(), f"mkdocs.yml nav lists {page}, which has no file {source}"


def test_the_patterns_read_as_mkdocs_reads_them():
    assert _matches("/results/**/*.md", "results/latest/RESULTS.md")
    assert not _matches("/results/**/*.md", "RESULTS.md")
    assert not _matches("/results/**/*.md", "notebook/results/x.md")
    assert _matches("drafts/", "notebook/drafts/a.md")


def _identifiers() -> list[tuple[str, str]]:
    found = []
    for page in sorted(DOCS.rglob("*.md")):
        for line in page.read_text("utf-8").splitlines():
            m = re.match(r"^:::\s+(\S+)\s*$", line)
            if m:
                found.append((page.relative_to(DOCS).as_posix(), m.group(1)))
    return found


# pyproject's package-dir: the installed package -> its folder in the checkout.
_PACKAGE_DIRS = {"mjdrive.train": "train", "mjdrive.models": "models", "mjdrive": "mjdrive"}


def _resolve(identifier: str) -> None:
    """Raise unless ``identifier`` names a module of an installed package, or a top-level
    name that such a module defines.

    Read from the checkout, as mkdocstrings reads it (``paths: [.]``), without importing: the
    module's file must exist in a package that pyproject.toml installs, and a name must be
    defined (or imported) at the top of that file.
    """
    if identifier == "train" or identifier.startswith("train."):
        identifier = "mjdrive." + identifier  # the checkout's train/ is mjdrive.train
    parts = identifier.split(".")
    packages = re.findall(r'"(mjdrive(?:\.[\w.]+)?)"', (ROOT / "pyproject.toml").read_text())
    for i in range(len(parts), 0, -1):
        module = ".".join(parts[:i])
        base = next((b for b in _PACKAGE_DIRS if module == b or module.startswith(b + ".")), None)
        if base is None:
            continue
        folder = ROOT / _PACKAGE_DIRS[base] / Path(*parts[len(base.split(".")) : i])
        source = folder / "__init__.py" if folder.is_dir() else folder.with_suffix(".py")
        if not source.is_file():
            continue
        package = module if source.name == "__init__.py" else module.rpartition(".")[0]
        assert package in packages, f"{identifier}: pyproject.toml does not install {package}"
        rest = parts[i:]
        if not rest:
            return
        names = set()
        for node in ast.parse(source.read_text("utf-8")).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                names.update(t.id for t in targets if isinstance(t, ast.Name))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
        if rest[0] not in names:
            raise AttributeError(f"{source.relative_to(ROOT)} defines no {rest[0]!r}")
        return
    raise ModuleNotFoundError(f"no module of {identifier} in the checkout")


def test_every_api_identifier_resolves():
    found = _identifiers()
    documented = {ident for _, ident in found}
    assert {
        "mjdrive.suite",
        "mjdrive.gym_env",
        "mjdrive.vector",
        "mjdrive.centerline",
    } <= documented
    api_pages = {p.relative_to(DOCS).as_posix() for p in (DOCS / "api").glob("*.md")}
    assert api_pages <= {page for page, _ in found} | {"api/index.md"}
    for page, identifier in found:
        try:
            _resolve(identifier)
        except (ImportError, AttributeError, AssertionError) as exc:
            pytest.fail(f"docs/{page}: `::: {identifier}` does not resolve ({exc!r})")


@pytest.mark.slow
def test_the_site_builds_in_strict_mode(tmp_path):
    require_module("mkdocs", "docs")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(CONFIG), "-d", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (site / "index.html").is_file() and (site / "api/gym_env/index.html").is_file()
    html = (site / "index.html").read_text("utf-8")
    assert 'href="TASK/"' in html  # README's links to docs/TASK.md, rewritten
