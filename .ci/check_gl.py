"""Check that the headless OpenGL backends really render, naming the package when one fails.

Run by hand or by ``.ci/run`` (after the dev install; it needs mjdrive and MuJoCo):

    python .ci/check_gl.py                  # EGL and OSMesa
    python .ci/check_gl.py osmesa           # one backend
    python .ci/check_gl.py --library egl=libEGL_missing.so.1 egl   # simulate a missing libEGL

For each backend it (1) loads the backend's shared library with mjdrive.gl's probe (gl.py
on its own: importing the package would already create a GL display), then (2) in a fresh
interpreter with ``MUJOCO_GL=<backend>`` (MuJoCo reads it once, on import) creates MuJoCo's
GL context through :func:`mjdrive.render.render_frame`, renders a small scene and checks the
context class and that the frame is not blank. A failure names the Debian package that
provides the backend and the ``apt-get`` line that fixes it.

Exit status: 1 if a backend fails and ``CI`` is set to a true value (``CI=true``, ``CI=1``),
where the GL tests must not skip, or with ``--strict``; otherwise 0, with a warning (the
GL tests then skip locally).
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from types import ModuleType

#: The Debian packages that provide each headless backend: libegl1 is the EGL loader (glvnd),
#: libgl1-mesa-dri Mesa's software driver behind it on a machine without a GPU.
PACKAGES = {"egl": "libegl1 libgl1-mesa-dri", "osmesa": "libosmesa6"}
NAMES = {"egl": "EGL", "osmesa": "OSMesa"}
_TRUE = ("1", "true", "yes", "on")

_RENDER = """
    import json, sys
    import mujoco
    from mjdrive import gl, render
    import mujoco.rendering.classic.gl_context as ctx
    xml = '''<mujoco><worldbody><light pos="0 0 3"/>
      <geom type="box" size=".3 .3 .3" rgba="1 0 0 1"/></worldbody></mujoco>'''
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    frame = render.render_frame((model, data), camera=-1, width=64, height=48)
    print(json.dumps({"backend": gl.require_backend(), "context": ctx.GLContext.__module__,
                      "shape": list(frame.shape), "std": float(frame.std())}))
"""


@functools.cache
def _gl_probe() -> ModuleType:
    """mjdrive/gl.py loaded on its own, without ``mjdrive/__init__.py``.

    Importing the package imports dm_control, which creates a GL display on import
    (``MUJOCO_GL=egl`` by default) and raises when the backend is broken: this process only
    probes the libraries, and rendering is left to the fresh interpreter. gl.py imports
    nothing from mjdrive, MuJoCo or dm_control, so it loads alone.
    """
    spec = importlib.util.find_spec("mjdrive")  # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("check_gl: mjdrive is not installed: pip install -e '.[dev]' first")
    path = os.path.join(list(spec.submodule_search_locations)[0], "gl.py")
    gl_spec = importlib.util.spec_from_file_location("_check_gl_probe", path)
    assert gl_spec is not None and gl_spec.loader is not None, path
    module = importlib.util.module_from_spec(gl_spec)
    sys.modules[gl_spec.name] = module  # @dataclass looks its module up there
    gl_spec.loader.exec_module(module)
    return module


def in_ci() -> bool:
    """Whether ``CI`` is set to a true value."""
    return os.environ.get("CI", "").strip().lower() in _TRUE


def fix(backend: str) -> str:
    return f"apt-get install -y {PACKAGES[backend]}"


def _packages(backend: str) -> str:
    pkgs = PACKAGES[backend]
    return f"packages {pkgs} are" if " " in pkgs else f"package {pkgs} is"


def check(backend: str, library: str | None = None) -> str | None:
    """None if ``backend`` renders, else the problem (naming the package and the fix)."""
    gl = _gl_probe()
    name = NAMES[backend]
    where = f"{name} (MUJOCO_GL={backend})"
    libs = (library,) if library else gl._LIBRARIES[backend]
    if library:
        gl._LIBRARIES[backend] = libs  # the probe below then tries only this library
    if not gl._library_loads(backend):
        return (
            f"{where}: {' / '.join(libs)} cannot be loaded; "
            f"{_packages(backend)} missing. Fix: {fix(backend)}"
        )
    if library:
        return None  # a library chosen by hand: the loader check is all we can do
    env = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "DISPLAY")}
    env.pop("WAYLAND_DISPLAY", None)
    env["MUJOCO_GL"] = backend
    code = textwrap.dedent(_RENDER)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
        )
    except subprocess.TimeoutExpired:
        return f"{where}: rendering a frame hung for 120 s. Fix: {fix(backend)}"
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        return (
            f"{where}: the library loads but MuJoCo cannot render with it "
            f"({tail}); check that {_packages(backend)} installed. Fix: {fix(backend)}"
        )
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    if info["backend"] != backend or not info["context"].startswith(f"mujoco.{backend}"):
        return f"{name}: asked for MUJOCO_GL={backend}, MuJoCo used {info}. Fix: {fix(backend)}"
    if info["shape"] != [48, 64, 3] or info["std"] < 1.0:
        return f"{where}: a blank or malformed frame {info}. Fix: {fix(backend)}"
    print(f"check_gl: {where} OK ({info['context']}, frame std {info['std']:.1f})")
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("backends", nargs="*", metavar="BACKEND", help="egl, osmesa (default both)")
    parser.add_argument(
        "--library",
        action="append",
        default=[],
        metavar="BACKEND=SONAME",
        help="probe this library for a backend instead of the usual ones (to simulate a "
        "missing backend: --library egl=libEGL_missing.so.1)",
    )
    parser.add_argument("--strict", action="store_true", help="exit 1 on a failure outside CI")
    args = parser.parse_args(argv)
    libraries = dict(item.split("=", 1) for item in args.library)
    for key in [*args.backends, *libraries]:
        if key not in PACKAGES:
            parser.error(f"unknown backend {key!r}: use {' or '.join(PACKAGES)}")
    problems = [p for b in args.backends or PACKAGES if (p := check(b, libraries.get(b)))]
    if not problems:
        return 0
    strict = in_ci() or args.strict
    level = "error" if strict else "warning"
    for problem in problems:
        print(f"check_gl: {level}: {problem}", file=sys.stderr)
    if strict:
        why = f"CI={os.environ['CI']}" if in_ci() else "--strict"
        print(
            f"check_gl: {why}: a missing GL backend fails the run (the render tests must not "
            "skip in CI)",
            file=sys.stderr,
        )
        return 1
    print("check_gl: the tests that need it will skip (they fail under CI=true)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
