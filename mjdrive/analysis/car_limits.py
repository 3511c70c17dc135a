"""What the car really does: acceleration, braking, cornering grip and chassis pitch, measured.

The drive controller *asks* for at most 5 m/s^2 up, 8 m/s^2 down and 6 m/s^2 sideways
(``mjdrive.suite.track``); the 40 N m motors and the tyres' grip decide what the car
*achieves*. Those figures say how early a policy must brake for a hairpin it can see 20 m
ahead, and how fast a lap can really be (``python -m mjdrive.analysis.lap_bound --measured``).
Measured on an open floor: the track's walls are made non-colliding for the test drives.

    python -m mjdrive.analysis.car_limits
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from mjdrive import suite
from mjdrive.car import ACCELERATION, DECELERATION, LATERAL_ACCELERATION

__all__ = ["CarLimits", "straight_run", "cornering_run", "measure", "main"]

STRAIGHT, BRAKE, STRAIGHT_LEFT = 0, 1, 2


@dataclass
class CarLimits:
    """Measured figures; accelerations in m/s^2, distances in m, angles in degrees."""

    acceleration: float
    """Mean acceleration from rest to ``from_speed`` under action ``straight``."""
    deceleration: float
    """Mean deceleration from ``from_speed`` to a stop under action ``brake``."""
    stopping_distance: float
    """Distance driven from the first ``brake`` step until the car stops."""
    from_speed: float
    """Speed (m/s) at which braking began."""
    lateral_acceleration: float
    """Largest steady v * yaw rate while turning (``straight_left``)."""
    max_pitch_deg: float
    """Largest |chassis pitch| during these drives (the range rays tilt with it)."""


def _open_floor_env():
    env = suite.load(
        "track",
        "fixed_start",
        task_kwargs={"track": "oval", "stall_time": 0.0},
        environment_kwargs={"time_limit": 600.0},
    )
    env.reset()
    model = env.physics.model
    walls = sorted(env.physics.layout.walls)
    model.geom_contype[walls] = 0
    model.geom_conaffinity[walls] = 0
    return env


def _pitch_deg(physics) -> float:
    w, x, y, z = physics.named.data.qpos["car_root"][3:7]
    return math.degrees(math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))))


def straight_run(from_speed: float = 12.0) -> dict:
    """Accelerate from rest to ``from_speed``, then brake to a stop; per-step arrays."""
    if not 0 < from_speed < 20:
        raise ValueError(f"from_speed must be in (0, 20) m/s, got {from_speed!r}")
    env = _open_floor_env()
    ph, dt = env.physics, env.control_timestep()
    speeds, pitch, phase, xy = [], [], [], []
    braking = False
    for _ in range(int(60.0 / dt)):
        braking = braking or ph.forward_speed() >= from_speed
        env.step(BRAKE if braking else STRAIGHT)
        speeds.append(ph.forward_speed())
        pitch.append(_pitch_deg(ph))
        phase.append(braking)
        xy.append(ph.pose()[:2])
        if braking and speeds[-1] < 0.05:
            break
    return {
        "dt": dt,
        "speed": np.array(speeds),
        "pitch": np.array(pitch),
        "braking": np.array(phase),
        "xy": np.array(xy),
    }


def cornering_run(seconds: float = 8.0) -> dict:
    """Hold ``straight_left`` from rest: the speed rises while the controller caps the turn."""
    env = _open_floor_env()
    ph, dt = env.physics, env.control_timestep()
    speed, yaw_rate, pitch = [], [], []
    for _ in range(int(seconds / dt)):
        env.step(STRAIGHT_LEFT)
        speed.append(ph.speed())
        yaw_rate.append(ph.yaw_rate())
        pitch.append(_pitch_deg(ph))
    return {
        "dt": dt,
        "speed": np.array(speed),
        "yaw_rate": np.array(yaw_rate),
        "pitch": np.array(pitch),
    }


def measure(from_speed: float = 12.0) -> CarLimits:
    """The figures of :class:`CarLimits` from one straight run and one cornering run."""
    s = straight_run(from_speed)
    v, dt, braking = s["speed"], s["dt"], s["braking"]
    k = int(np.argmax(braking))  # first braking step
    v_brake = float(v[k - 1])
    accel = v_brake / (k * dt)
    decel = v_brake / ((len(v) - k) * dt)
    path = np.linalg.norm(np.diff(s["xy"][k - 1 :], axis=0), axis=1).sum()
    c = cornering_run()
    lateral = c["speed"] * np.abs(c["yaw_rate"])
    steady = lateral[len(lateral) // 2 :]  # past the spin-up
    return CarLimits(
        acceleration=float(accel),
        deceleration=float(decel),
        stopping_distance=float(path),
        from_speed=v_brake,
        lateral_acceleration=float(np.median(steady)),
        max_pitch_deg=float(max(np.abs(s["pitch"]).max(), np.abs(c["pitch"]).max())),
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--from-speed",
        type=float,
        default=12.0,
        help="speed at which the braking test begins, m/s (default 12)",
    )
    a = p.parse_args(argv)
    try:
        lim = measure(a.from_speed)
    except ValueError as exc:
        print(f"car_limits: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"asked (drive controller): acceleration {ACCELERATION:g}, braking {DECELERATION:g}, "
        f"lateral {LATERAL_ACCELERATION:g} m/s^2"
    )
    print(
        f"achieved: acceleration {lim.acceleration:.2f} m/s^2 (0 -> {lim.from_speed:.1f} m/s), "
        f"braking {lim.deceleration:.2f} m/s^2, stopping distance {lim.stopping_distance:.1f} m "
        f"from {lim.from_speed:.1f} m/s, lateral {lim.lateral_acceleration:.2f} m/s^2, "
        f"max |pitch| {lim.max_pitch_deg:.2f} deg"
    )
    print({k: round(v, 3) for k, v in asdict(lim).items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
