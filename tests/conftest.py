"""Shared fixtures. Rendering tests choose their GL backend in subprocesses."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
