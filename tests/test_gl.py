"""The GL backend rule of mjdrive.gl (docs/RENDERING.md).

The rule itself is tested in-process (mjdrive.gl never imports MuJoCo; the environment is
restored by monkeypatch). Anything that depends on which backend MuJoCo really loads runs
in a fresh interpreter.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mjdrive import gl

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def clean_gl(monkeypatch):
    """No GL variables, no display, nothing settled yet."""
    for var in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(gl, "_settled", None)
    return monkeypatch


def _libs(monkeypatch, *available: str) -> None:
    monkeypatch.setattr(gl, "_library_loads", lambda name: name in available)


def test_headless_prefers_egl(clean_gl):
    _libs(clean_gl, "egl", "osmesa")
    assert gl.settle_backend() == "egl"
    assert os.environ["MUJOCO_GL"] == "egl"
    assert os.environ["PYOPENGL_PLATFORM"] == "egl"
    assert gl.require_backend() == "egl"


def test_headless_falls_back_to_osmesa(clean_gl):
    _libs(clean_gl, "osmesa")
    assert gl.settle_backend() == "osmesa"
    assert os.environ["MUJOCO_GL"] == "osmesa"
    assert os.environ["PYOPENGL_PLATFORM"] == "osmesa"


def test_no_gl_at_all_fails_lazily_with_install_hint(clean_gl):
    _libs(clean_gl)
    assert gl.settle_backend() == ""  # no exception: importing mjdrive must work
    assert "MUJOCO_GL" not in os.environ
    with pytest.raises(gl.GLBackendError) as err:
        gl.require_backend()
    msg = str(err.value)
    for needle in ("EGL", "OSMesa", "apt-get install libegl1", "apt-get install libosmesa6"):
        assert needle in msg
    assert isinstance(err.value, RuntimeError)


def test_display_means_glfw(clean_gl):
    _libs(clean_gl, "egl", "osmesa")
    clean_gl.setenv("DISPLAY", ":0")
    assert gl.settle_backend() == "glfw"
    assert os.environ["MUJOCO_GL"] == "glfw"
    assert "PYOPENGL_PLATFORM" not in os.environ


def test_preferred_wins_when_loadable(clean_gl):
    _libs(clean_gl, "egl", "osmesa")
    assert gl.settle_backend("osmesa") == "osmesa"
    clean_gl.setattr(gl, "_settled", None)
    clean_gl.delenv("MUJOCO_GL")
    clean_gl.delenv("PYOPENGL_PLATFORM")
    _libs(clean_gl, "egl")
    assert gl.settle_backend("osmesa") == "egl"  # not loadable: the automatic rule applies


@pytest.mark.parametrize("value", ["egl", "osmesa", "glfw", " EGL "])
def test_explicit_mujoco_gl_is_respected(clean_gl, value):
    _libs(clean_gl, "egl", "osmesa")
    clean_gl.setenv("MUJOCO_GL", value)
    clean_gl.setenv("DISPLAY", ":0")  # would mean glfw if MUJOCO_GL were unset
    assert gl.settle_backend("osmesa") == value.strip().lower()


def test_explicit_backend_with_missing_library_fails_lazily(clean_gl):
    _libs(clean_gl, "egl")
    clean_gl.setenv("MUJOCO_GL", "osmesa")
    assert gl.settle_backend() == "osmesa"
    with pytest.raises(gl.GLBackendError, match="libosmesa6"):
        gl.require_backend()


def test_conflicting_pyopengl_platform_is_reported(clean_gl):
    _libs(clean_gl, "egl", "osmesa")
    clean_gl.setenv("MUJOCO_GL", "egl")
    clean_gl.setenv("PYOPENGL_PLATFORM", "osmesa")
    gl.settle_backend()
    with pytest.raises(gl.GLBackendError, match="PYOPENGL_PLATFORM"):
        gl.require_backend()


def test_disabled_rendering(clean_gl):
    clean_gl.setenv("MUJOCO_GL", "disable")
    assert gl.settle_backend() == ""
    with pytest.raises(gl.GLBackendError, match="switched off"):
        gl.require_backend()


@pytest.mark.parametrize("value", ["bogus", "cgl", "wgl"])
def test_bad_mujoco_gl_is_a_clear_value_error(clean_gl, value):
    clean_gl.setenv("MUJOCO_GL", value)
    with pytest.raises(ValueError) as err:
        gl.settle_backend()
    for name in ("egl", "osmesa", "glfw", value):
        assert name in str(err.value)


def test_settle_is_idempotent(clean_gl):
    _libs(clean_gl, "egl")
    assert gl.settle_backend() == "egl"
    clean_gl.setenv("MUJOCO_GL", "osmesa")  # later changes do not re-decide
    assert gl.settle_backend() == "egl"


# ---------------------------------------------------------------------- fresh interpreters
def _python(code: str, **env: str | None) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    full.pop("DISPLAY", None)
    full.pop("WAYLAND_DISPLAY", None)
    for key, value in env.items():
        if value is not None:
            full[key] = value
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=full,
        cwd=REPO,
        timeout=120,
    )


def test_gl_module_does_not_import_mujoco():
    path = REPO / "mjdrive" / "gl.py"
    proc = _python(
        f"""
        import importlib.util, sys
        spec = importlib.util.spec_from_file_location("gl_alone", {str(path)!r})
        mod = sys.modules["gl_alone"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        mod.settle_backend()
        assert "mujoco" not in sys.modules and "dm_control" not in sys.modules, sorted(sys.modules)
        print("ok", mod.backend())
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert importlib.util.find_spec("mjdrive.gl") is not None


def test_bogus_backend_in_subprocess_gives_the_clear_error():
    proc = _python("import mjdrive.render", MUJOCO_GL="bogus")
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ValueError"), proc.stderr
    assert "MUJOCO_GL='bogus' is not a valid OpenGL backend" in last
    assert "egl, osmesa, glfw" in last


def test_no_gl_import_works_and_render_raises_in_subprocess():
    proc = _python(
        """
        import os
        import mjdrive.gl as gl
        # A machine without libEGL and libOSMesa: undo what `import mjdrive` settled.
        gl._library_loads = lambda name: False
        gl._settled = None
        os.environ.pop("MUJOCO_GL", None)
        os.environ.pop("PYOPENGL_PLATFORM", None)
        assert gl.settle_backend() == ""
        import mjdrive.render as render  # importing must work without GL
        import mujoco
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        try:
            render.render_frame((model, mujoco.MjData(model)), camera=-1)
        except gl.GLBackendError as err:
            print("GLBackendError:", err)
        else:
            raise SystemExit("rendering should have failed")
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert "GLBackendError:" in proc.stdout
    assert "libosmesa6" in proc.stdout and "libegl1" in proc.stdout
