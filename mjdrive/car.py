"""The car's interface to the task: its sensors, its action table and its drive controller.

One definition each of what the task, the vector env, the analysis tools and the benchmarks
share: the number of rangefinders and their cutoff d_max, the speed normalisation v_max, the
seven actions of the paper's eq. 3 as drive commands, and :func:`wheel_targets`, which turns a
command into wheel-speed targets for the force-limited wheel servos of ``models/car.xml``.
Pure numpy: importing it costs nothing and pulls in neither MuJoCo nor torch.
"""

from __future__ import annotations

import math

import numpy as np

#: Rangefinders on the car, 45 degrees apart (sites ``range_0`` .. ``range_7`` in car.xml).
N_RAYS = 8
#: Rangefinder cutoff d_max (m); a miss reads d_max.
D_MAX = 20.0
#: Speed used to normalise v (m/s): the car's top speed (wheel 100 rad/s x 0.2 m).
V_MAX = 20.0
#: Length of the paper's state S_t: the rays, the speed and the heading error.
STATE_DIM = N_RAYS + 2

#: Per action (eq. 3), what the drive controller is asked for: ``(forward speed m/s, path
#: curvature 1/m, yaw rate rad/s)``, counter-clockwise positive. Turning while driving is a
#: curvature (like a steering angle); turning on the spot a yaw rate.
ACTION_TABLE = np.array(
    [
        [20.0, 0.0, 0.0],  # a1 straight: speed up toward top speed
        [0.0, 0.0, 0.0],  # a2 slow down / brake
        [20.0, 1 / 3, 0.0],  # a3 straight + left (3 m radius)
        [20.0, -1 / 3, 0.0],  # a4 straight + right
        [0.0, 0.0, 1.5],  # a5 turn left in place
        [0.0, 0.0, -1.5],  # a6 turn right in place
        [-3.0, 0.0, 0.0],  # a7 reverse
    ]
)
ACTION_NAMES = (
    "straight",
    "brake",
    "straight_left",
    "straight_right",
    "turn_left",
    "turn_right",
    "reverse",
)
N_ACTIONS = len(ACTION_TABLE)
#: Top forward speed any action asks for (m/s).
TOP_SPEED = float(ACTION_TABLE[:, 0].max())

#: The drive controller ramps its forward-speed command from the measured forward speed at
#: these rates (m/s^2) and caps the lateral acceleration a curvature asks for (m/s^2); the
#: wheel motors (force-limited velocity servos) then track
#: ``(v -/+ yaw_rate * track_width / 2) / wheel_radius``. The 40 N m motor torque and tyre
#: friction limit what the car really does (``python -m mjdrive.analysis.car_limits``).
ACCELERATION = 5.0
DECELERATION = 8.0
LATERAL_ACCELERATION = 6.0


def wheel_targets(command, v, dt, half_track, wheel_radius, top_wheel_speed):
    """The drive controller: wheel speed targets (rad/s) for ``(speed, curvature, yaw rate)``.

    The forward-speed command is ramped from the measured forward speed ``v`` by at most
    ``ACCELERATION * dt`` up or ``DECELERATION * dt`` down, so the servos never saturate on a
    speed change and keep their authority over the yaw rate; a curvature becomes a yaw rate
    ``curvature * v``, capped at ``LATERAL_ACCELERATION / v``.

    Args:
        command: ``(forward speed m/s, curvature 1/m, yaw rate rad/s)``, e.g. an
            ``ACTION_TABLE`` row.
        v: Measured forward speed (m/s).
        dt: Control step (s).
        half_track: Half the distance between the wheels (m).
        wheel_radius: Wheel radius (m).
        top_wheel_speed: The servos' control range (rad/s).

    Returns:
        ``(left, right)`` wheel speed targets (rad/s).
    """
    v_cmd = min(max(float(command[0]), v - DECELERATION * dt), v + ACCELERATION * dt)
    rate = float(command[2])
    if command[1]:
        speed = abs(v_cmd)
        turn = min(abs(float(command[1])) * speed, LATERAL_ACCELERATION / max(speed, 1e-6))
        rate += math.copysign(turn, float(command[1]))
    half = rate * half_track
    left = min(max((v_cmd - half) / wheel_radius, -top_wheel_speed), top_wheel_speed)
    right = min(max((v_cmd + half) / wheel_radius, -top_wheel_speed), top_wheel_speed)
    return left, right


def wheel_targets_batch(commands, v, dt, half_track, wheel_radius, top_wheel_speed):
    """:func:`wheel_targets` for many cars at once, element for element bit-identical to it.

    Every operation is the scalar one applied elementwise, in the same order; ``min``/``max``
    are written as ``np.where`` so ties and NaNs resolve the way Python's built-ins do.

    Args:
        commands: ``(N, 3)`` rows of ``(forward speed m/s, curvature 1/m, yaw rate rad/s)``.
        v: ``(N,)`` measured forward speeds (m/s).
        dt: Control step (s).
        half_track: Half the distance between the wheels (m).
        wheel_radius: Wheel radius (m).
        top_wheel_speed: The servos' control range (rad/s).

    Returns:
        ``(N, 2)`` array of ``(left, right)`` wheel speed targets (rad/s).
    """
    commands = np.asarray(commands, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    v_cmd = _py_min(_py_max(commands[:, 0], v - DECELERATION * dt), v + ACCELERATION * dt)
    curvature, rate = commands[:, 1], commands[:, 2]
    if curvature.any():
        speed = np.abs(v_cmd)
        turn = _py_min(np.abs(curvature) * speed, LATERAL_ACCELERATION / _py_max(speed, 1e-6))
        rate = np.where(curvature != 0, rate + np.copysign(turn, curvature), rate)
    half = rate * half_track
    # v - half and v + half as v + half * (-1, +1): negation is exact, so bit for bit the same.
    wheels = (v_cmd[:, None] + half[:, None] * _SIDES) / wheel_radius
    return _py_min(_py_max(wheels, -top_wheel_speed), top_wheel_speed)


_SIDES = np.array([-1.0, 1.0])  # left, right


def _py_max(a, b):
    """Python's ``max(a, b)`` elementwise: ``a`` unless ``b > a``."""
    return np.where(b > a, b, a)


def _py_min(a, b):
    """Python's ``min(a, b)`` elementwise: ``a`` unless ``b < a``."""
    return np.where(b < a, b, a)


def validate_action(action) -> int:
    """Returns ``action`` as an int in ``0..6``; anything else raises a ``ValueError`` that
    names the valid actions (a float such as ``2.0`` is accepted, ``2.5`` is not)."""
    n = N_ACTIONS
    if (type(action) is int or isinstance(action, np.integer)) and 0 <= action < n:
        return int(action)  # the common case, fast
    arr = np.asarray(action)
    if arr.shape not in ((), (1,)):
        raise ValueError(
            f"action must be a single integer in 0..{n - 1}, got an array of shape {arr.shape}"
        )
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"action must be an integer in 0..{n - 1}, got {action!r}")
    value = arr.reshape(()).item()
    if isinstance(value, float) and not float(value).is_integer():
        raise ValueError(f"action must be an integer in 0..{n - 1}, got {action!r}")
    value = int(value)
    if not 0 <= value < n:
        raise ValueError(
            f"action {value} is out of range: the {n} actions are 0..{n - 1} "
            f"({', '.join(ACTION_NAMES)})"
        )
    return value
