"""Settle the OpenGL backend (``MUJOCO_GL``) before MuJoCo creates a GL context.

MuJoCo and dm_control read ``MUJOCO_GL`` once, when they are first imported, so this module
must run first: ``mjdrive/__init__.py`` calls :func:`settle_backend` before it imports
anything that imports ``mujoco``. This module therefore never imports ``mujoco`` or
``dm_control`` itself.

The rule (documented in ``docs/RENDERING.md``):

1. ``MUJOCO_GL`` already set: respect it. It must be ``egl``, ``osmesa`` or ``glfw``
   (or one of MuJoCo's "off" spellings, ``disable``, which switches rendering off);
   anything else raises :class:`ValueError` at once, because MuJoCo itself would refuse to
   import with it.
2. Otherwise, a display (``DISPLAY`` or ``WAYLAND_DISPLAY``): ``glfw``.
3. Otherwise (headless): ``egl`` if ``libEGL`` loads, else ``osmesa`` if ``libOSMesa``
   loads, else no backend. A missing backend is *recorded*, not raised: ``import mjdrive``
   works on a machine without any GL, and only rendering fails, with a
   :class:`GLBackendError` from :func:`require_backend` that names both backends and the
   packages to install.

For ``egl`` and ``osmesa`` the PyOpenGL platform (``PYOPENGL_PLATFORM``) is set to the same
value, as MuJoCo's and dm_control's EGL/OSMesa contexts require.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from dataclasses import dataclass

__all__ = [
    "BACKENDS",
    "GLBackendError",
    "backend",
    "require_backend",
    "settle_backend",
]

#: The values of ``MUJOCO_GL`` that mjdrive renders with.
BACKENDS = ("egl", "osmesa", "glfw")
#: MuJoCo's spellings of "no rendering"; accepted, and rendering then raises GLBackendError.
_DISABLED = ("disable", "disabled", "off", "false", "0")

# Shared-library names tried for each headless backend (first the sonames, then the linker).
_LIBRARIES = {
    "egl": ("libEGL.so.1", "libEGL.so", "EGL"),
    "osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so", "OSMesa"),
}
_INSTALL_HINT = (
    "Install one of them: `apt-get install libegl1` (EGL, preferred; on GPU machines the "
    "vendor driver provides libEGL) or `apt-get install libosmesa6` (OSMesa, software "
    "rendering), or run with a display and MUJOCO_GL=glfw."
)


class GLBackendError(RuntimeError):
    """No usable OpenGL backend for offscreen rendering."""


@dataclass
class _Settled:
    backend: str  # "" when no backend could be chosen
    source: str  # "MUJOCO_GL", "preferred", "display", "headless" or "none"
    problem: str | None = None  # why rendering will fail, raised by require_backend()
    mujoco_imported_first: bool = False  # mujoco was imported before MUJOCO_GL was settled


_settled: _Settled | None = None


def _library_loads(name: str) -> bool:
    """Whether the shared library for a headless backend can be loaded with ctypes."""
    for lib in _LIBRARIES[name]:
        path = lib if lib.startswith("lib") else ctypes.util.find_library(lib)
        if not path:
            continue
        try:
            ctypes.CDLL(path)
        except OSError:
            continue
        return True
    if name == "osmesa" and os.environ.get("PYOPENGL_OSMESA_LIB_PATH"):
        try:
            ctypes.CDLL(os.environ["PYOPENGL_OSMESA_LIB_PATH"])
            return True
        except OSError:
            pass
    return False


def _validate(name: str, what: str) -> str:
    value = name.strip().lower()
    if value not in BACKENDS + _DISABLED:
        raise ValueError(
            f"{what}={name!r} is not a valid OpenGL backend: use one of "
            f"{', '.join(BACKENDS)} (or 'disable' to switch rendering off)."
        )
    return value


def _set_pyopengl_platform(name: str) -> str | None:
    """Make PYOPENGL_PLATFORM agree with a headless backend; return a problem if it can't."""
    if name not in ("egl", "osmesa"):
        return None
    current = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if not current:
        os.environ["PYOPENGL_PLATFORM"] = name
        return None
    if current != name:
        return (
            f"MUJOCO_GL={name} but PYOPENGL_PLATFORM={current}: MuJoCo's {name} context needs "
            f"PYOPENGL_PLATFORM unset or equal to {name!r}."
        )
    return None


def settle_backend(preferred: str | None = None) -> str:
    """Choose the OpenGL backend and export it as ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``).

    Idempotent: once settled, a call without ``preferred`` returns the first answer. It never
    raises for a missing GL library: the problem is kept and raised by
    :func:`require_backend`.

    Args:
        preferred: a backend to try first when ``MUJOCO_GL`` is unset (``"egl"``,
            ``"osmesa"`` or ``"glfw"``); it is used only if it can be loaded, otherwise the
            automatic rule applies. An explicit ``MUJOCO_GL`` always wins.

    Returns:
        The backend name (``"egl"``, ``"osmesa"`` or ``"glfw"``), or ``""`` when there is
        none (rendering is switched off or no GL library was found).

    Raises:
        ValueError: ``MUJOCO_GL`` (or ``preferred``) is not a valid backend name.
    """
    global _settled
    if _settled is not None and preferred is None:
        return _settled.backend
    mujoco_first = "mujoco" in sys.modules
    env = os.environ.get("MUJOCO_GL", "").strip()
    if preferred is not None:
        preferred = _validate(preferred, "preferred")

    if env:
        name = _validate(env, "MUJOCO_GL")
        if name in _DISABLED:
            _settled = _Settled("", "MUJOCO_GL", f"rendering is switched off (MUJOCO_GL={env}).")
            return ""
        problem = _set_pyopengl_platform(name)
        if problem is None and name in _LIBRARIES and not _library_loads(name):
            lib = _LIBRARIES[name][0]
            problem = f"MUJOCO_GL={name} but {lib} cannot be loaded. {_INSTALL_HINT}"
        # MuJoCo read the same variable when it was imported, so importing it first is fine.
        _settled = _Settled(name, "MUJOCO_GL", problem)
        return name

    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    candidates: list[tuple[str, str]] = []
    if preferred and preferred not in _DISABLED:
        candidates.append((preferred, "preferred"))
    if has_display:
        candidates.append(("glfw", "display"))
    pyopengl = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    headless = ["osmesa", "egl"] if pyopengl == "osmesa" else ["egl", "osmesa"]
    candidates += [(name, "headless") for name in headless]

    for name, source in candidates:
        if name == "glfw" or _library_loads(name):
            os.environ["MUJOCO_GL"] = name
            problem = _set_pyopengl_platform(name)
            _settled = _Settled(name, source, problem, mujoco_imported_first=mujoco_first)
            return name

    _settled = _Settled(
        "",
        "none",
        "no OpenGL backend for headless rendering: neither EGL (libEGL.so.1) nor OSMesa "
        f"(libOSMesa) can be loaded and there is no display. {_INSTALL_HINT}",
    )
    return ""


def backend() -> str:
    """The settled backend name (settling it first if needed); ``""`` when there is none."""
    if _settled is None:
        settle_backend()
    assert _settled is not None
    return _settled.backend


def require_backend() -> str:
    """Return the settled backend, or raise the recorded problem. Call before rendering.

    Returns:
        ``"egl"``, ``"osmesa"`` or ``"glfw"``.

    Raises:
        GLBackendError: no usable backend (the message says why and what to install).
    """
    name = backend()
    assert _settled is not None
    if _settled.problem is not None or not name:
        raise GLBackendError(_settled.problem or "no OpenGL backend.")
    return name


def mujoco_imported_first() -> bool:
    """Whether ``mujoco`` was imported before this module exported ``MUJOCO_GL``.

    MuJoCo then chose its GL context class from the unset variable (GLFW); ``mjdrive.render``
    corrects that before it creates a context.
    """
    return bool(_settled and _settled.mujoco_imported_first)
