"""The car's interface to the task: its sensors, its action table and its drive controller.

One definition each of what the task, the vector env, the analysis tools and the benchmarks
share: the number of rangefinders and their cutoff d_max, the speed normalisation v_max, the
seven actions of the paper's eq. 3 as drive commands, :func:`continuous_command`, which maps
the continuous action ``(speed, steer)`` in [-1, 1]^2 to a drive command of the same kind,
and :func:`wheel_targets`, which turns a command into wheel-speed targets for the
force-limited wheel servos of ``models/car.xml``.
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
#: ``ACTION_TABLE``'s rows as tuples of Python floats, the single env's command each step:
#: the drive controller reads a row's three numbers, one numpy call each from an array row.
ACTION_COMMANDS = tuple(tuple(row) for row in ACTION_TABLE.tolist())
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


# --- the continuous action ---------------------------------------------------------------
#: Bounds of the continuous action ``Box(2,)``: ``a = (speed, steer)`` in [-1, 1]^2, both
#: normalised (:func:`continuous_command` maps them to a drive command).
CONTINUOUS_LOW, CONTINUOUS_HIGH = -1.0, 1.0
#: Forward-speed command at ``a[0] = -1`` (m/s): the discrete table's reverse speed.
REVERSE_SPEED = float(-ACTION_TABLE[ACTION_NAMES.index("reverse"), 0])
#: Curvature at full steer and a speed command >= ``BLEND_SPEED`` (1/m): the discrete turns'.
MAX_CURVATURE = float(ACTION_TABLE[ACTION_NAMES.index("straight_left"), 1])
#: Yaw rate at full steer and a speed command of 0 (rad/s): the discrete turn in place.
TURN_IN_PLACE_RATE = float(ACTION_TABLE[ACTION_NAMES.index("turn_left"), 2])
#: Below this speed command (m/s) steering blends from a curvature into a yaw rate: a
#: curvature alone cannot turn a car that stands still.
BLEND_SPEED = REVERSE_SPEED
#: The box point that asks for exactly each ``ACTION_TABLE`` row:
#: ``continuous_command(DISCRETE_AS_CONTINUOUS[i]) == ACTION_TABLE[i]``.
DISCRETE_AS_CONTINUOUS = np.array(
    [[1.0, 0.0], [0.0, 0.0], [1.0, 1.0], [1.0, -1.0], [0.0, 1.0], [0.0, -1.0], [-1.0, 0.0]]
)


def validate_continuous_action(action, *, batched: bool = False) -> np.ndarray:
    """Returns ``action`` as a float64 array in the box, or raises naming the problem.

    Out-of-range actions are refused, not clipped: a policy that asks for 1.5 has a bug or an
    unbounded output, and clipping would hide it. Wrap the env in
    ``gymnasium.wrappers.ClipAction`` (or ``np.clip(a, -1, 1)``) to clip on purpose.

    Args:
        action: ``(speed, steer)``, shape ``(2,)``, real numbers in [-1, 1].
        batched: Also accept a batch of ``n`` actions, shape ``(n, 2)`` (vector envs).

    Returns:
        The action as a new float64 array of the same shape.

    Raises:
        TypeError: not an array of real numbers (a string, None, bools, complex numbers).
        ValueError: the wrong shape, NaN or inf, or a value outside [-1, 1].
    """
    want = "(2,) or (n, 2)" if batched else "(2,)"
    try:
        arr = np.array(action)
    except (TypeError, ValueError):
        arr = None
    if arr is None or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(
            f"a continuous action is an array of 2 real numbers (speed, steer) in [-1, 1], "
            f"got {action!r}"
        )
    if arr.shape != (2,) and not (batched and arr.ndim == 2 and arr.shape[1] == 2):
        hint = "; the discrete actions 0..6 belong to mjdrive/Track-v1" if arr.ndim == 0 else ""
        raise ValueError(
            f"a continuous action has shape {want} (speed, steer), got shape {arr.shape}{hint}"
        )
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        raise ValueError(f"a continuous action must be finite, got {action!r} (NaN or inf)")
    if (arr < CONTINUOUS_LOW).any() or (arr > CONTINUOUS_HIGH).any():
        raise ValueError(
            f"a continuous action lies in [-1, 1]^2, got {action!r}; clip it on purpose with "
            "gymnasium.wrappers.ClipAction or np.clip(a, -1, 1)"
        )
    return arr


def continuous_command(action) -> np.ndarray:
    """The drive command ``(speed m/s, curvature 1/m, yaw rate rad/s)`` of a continuous action.

    ``a[0]`` sets the forward-speed command piecewise linearly: -1 -> reverse at
    ``REVERSE_SPEED`` (3 m/s), 0 -> stop, +1 -> ``TOP_SPEED`` (20 m/s), the discrete table's
    limits, so the centre of the box is the brake. ``a[1]`` (steer) turns the nose
    counter-clockwise when positive, forwards, backwards or on the spot: with the weight
    ``w = min(|speed| / BLEND_SPEED, 1)`` it asks for a curvature ``a[1] * MAX_CURVATURE * w``
    (the discrete turns' 3 m radius) and a yaw rate ``a[1] * TURN_IN_PLACE_RATE * (1 - w)``
    (the discrete turn in place), so steering works at a standstill and the map is
    continuous. Every ``ACTION_TABLE`` row is the
    command of one box point (:data:`DISCRETE_AS_CONTINUOUS`).

    Args:
        action: ``(speed, steer)`` in [-1, 1]^2, shape ``(2,)``, or a batch ``(n, 2)``.

    Returns:
        float64 array of shape ``(3,)`` (``(n, 3)`` for a batch), an ``ACTION_TABLE``-like
        row for :func:`wheel_targets`.

    Raises:
        TypeError, ValueError: as :func:`validate_continuous_action`.
    """
    a = validate_continuous_action(action, batched=True)
    a_speed, steer = a[..., 0], a[..., 1]
    speed = np.where(a_speed >= 0.0, a_speed * TOP_SPEED, a_speed * REVERSE_SPEED)
    w = np.minimum(np.abs(speed) / BLEND_SPEED, 1.0)
    out = np.empty(a.shape[:-1] + (3,))
    out[..., 0] = speed
    out[..., 1] = steer * MAX_CURVATURE * w
    out[..., 2] = steer * TURN_IN_PLACE_RATE * (1.0 - w)
    return out + 0.0  # no negative zeros: the centre is exactly the brake row
