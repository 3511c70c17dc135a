"""mjdrive: learn to drive a walled MuJoCo track from eight range sensors.

Load tasks dm_control-style with ``mjdrive.suite.load("track", "dynamic_start")`` or from
Gymnasium with ``gymnasium.make("mjdrive/Track-v1", task="dynamic_start")``.
"""

# The GL backend must be settled before anything imports mujoco (see mjdrive/gl.py).
from mjdrive import gl as _gl

_gl.settle_backend()

from mjdrive import pretrained, suite  # noqa: E402
from mjdrive._version import __version__  # noqa: E402
from mjdrive.centerline import Track, load_track  # noqa: E402
from mjdrive.gym_env import register_envs  # noqa: E402

__all__ = ["Track", "load_track", "pretrained", "suite", "register_envs", "__version__"]

register_envs()
