"""Shared fixtures, and what a test may skip. Rendering tests choose their GL backend in
subprocesses.

A test that needs OpenGL or an optional extra *skips* on a machine without it, but *fails*
under ``CI=true`` (or ``CI=1``), where ``.ci/run`` installs both: CI must not pass by skipping
what it is there to check. Either way the message names what to install.

- ``@pytest.mark.gl``: the backend mjdrive settled in this process (``MUJOCO_GL``, ``egl``
  by default here) must be usable; ``@pytest.mark.gl("osmesa")``: that backend's library must
  load (for a test that renders with it in a fresh interpreter). As ``pytestmark`` it covers
  a module.
- ``require_gl(backend=None)``: the same check inside a test.
- ``require_module(name, extra)``: import an optional third-party module, e.g.
  ``ray = require_module("ray", "ray")`` at module level or inside a test.
- ``missing(reason)``: skip here, fail under CI (for a test that finds out late, e.g. from a
  subprocess's error, that the machine lacks something).

Tests import these with ``from conftest import ...``. The project's own modules are imported
plainly, never skipped: an import error there is a bug.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

#: The Debian packages that provide each headless backend (as in .ci/run and .ci/check_gl.py):
#: libegl1 is the EGL loader, libgl1-mesa-dri Mesa's software driver behind it without a GPU.
GL_PACKAGES = {"egl": "libegl1 libgl1-mesa-dri", "osmesa": "libosmesa6"}
_GL_NAMES = {"egl": "EGL", "osmesa": "OSMesa"}
_TRUE = ("1", "true", "yes", "on")


def in_ci() -> bool:
    """Whether ``CI`` is set to a true value (the rule of .ci/run and .ci/check_gl.py)."""
    return os.environ.get("CI", "").strip().lower() in _TRUE


def missing(reason: str) -> None:
    """Skip the calling test (or module) for want of ``reason``; under CI=true fail it."""
    __tracebackhide__ = True  # report the test's line, not this one
    if in_ci():
        pytest.fail(
            f"{reason} [CI={os.environ['CI']}: a test that needs it fails instead of skipping]",
            pytrace=False,
        )
    pytest.skip(reason, allow_module_level=True)


def gl_problem(backend: str | None = None) -> str | None:
    """None if ``backend`` can be used (None: the settled one), else why not and the fix."""
    from mjdrive import gl

    if backend is None:
        try:
            gl.require_backend()
        except gl.GLBackendError as exc:
            name = gl.backend()
            fix = (
                f"apt-get install -y {GL_PACKAGES[name]}"
                if name in GL_PACKAGES
                else f"apt-get install -y {GL_PACKAGES['egl']} (EGL) or {GL_PACKAGES['osmesa']} "
                "(OSMesa)"
            )
            return f"no usable OpenGL backend ({exc}). Fix: {fix}"
        return None
    if backend not in GL_PACKAGES:
        raise ValueError(f"unknown GL backend {backend!r}: use one of {sorted(GL_PACKAGES)}")
    if gl._library_loads(backend):
        return None
    libs = " / ".join(gl._LIBRARIES[backend])
    return (
        f"{_GL_NAMES[backend]} (MUJOCO_GL={backend}) cannot be used: {libs} cannot be loaded. "
        f"Fix: apt-get install -y {GL_PACKAGES[backend]}"
    )


def require_gl(backend: str | None = None) -> None:
    """Skip (fail under CI) unless the GL ``backend`` works (None: the settled backend)."""
    __tracebackhide__ = True
    problem = gl_problem(backend)
    if problem is not None:
        missing(problem)


def require_module(name: str, extra: str = "dev") -> ModuleType:
    """Import the optional third-party module ``name``, else skip (fail under CI), naming
    the extra that installs it."""
    __tracebackhide__ = True
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        problem = f"{name} is not installed ({exc}). Fix: pip install -e '.[{extra}]'"
    missing(problem)  # outside the except: no "during handling" traceback
    raise AssertionError("not reached: missing() skips or fails")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "gl(backend=None): needs OpenGL (the settled backend, or 'egl'/'osmesa'); skips "
        "without it, fails under CI=true",
    )


def _gl_problems(item: pytest.Item) -> list[str]:
    marks = item.iter_markers("gl")
    backends = dict.fromkeys(b for m in marks for b in (m.args or (None,)))
    return [p for b in backends if (p := gl_problem(b)) is not None]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if in_ci():
        return  # pytest_runtest_setup fails them instead
    for item in items:
        for problem in _gl_problems(item):  # a skip mark: reported at the test's line
            item.add_marker(pytest.mark.skip(reason=problem))


def pytest_runtest_setup(item: pytest.Item) -> None:
    if in_ci():
        for problem in _gl_problems(item):
            missing(problem)
