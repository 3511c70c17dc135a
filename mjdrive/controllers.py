"""A scripted pure-pursuit driver over the same seven actions the agent has.

It proves the track and car are drivable (the drivability test drives the paper track from
start to goal), gives a lap-time reference, and renders a video before any training:
``mjdrive-drive --track paper``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mjdrive.centerline import Track, load_track, wrap_angle

STRAIGHT, BRAKE, LEFT, RIGHT, TURN_LEFT, TURN_RIGHT, REVERSE = range(7)


class PurePursuitController:
    """Steers toward a look-ahead point on the centerline and brakes for the turns ahead.

    Args:
        track: The track to follow.
        lateral_accel: Cornering acceleration it allows itself (m/s^2).
        brake_decel: Deceleration it plans braking with (m/s^2).
        max_speed: Speed it never exceeds (m/s).
    """

    def __init__(
        self,
        track: Track | str,
        lateral_accel: float = 2.0,
        brake_decel: float = 1.5,
        max_speed: float = 10.0,
    ):
        self.track = load_track(track)
        self.lateral_accel = lateral_accel
        self.brake_decel = brake_decel
        self.max_speed = max_speed
        # Speed limit along the track from the curvature (heading change over +/-2 m).
        s = np.arange(0.0, self.track.length, 1.0)
        dpsi = wrap_angle(self.track.heading_at(s + 2.0) - self.track.heading_at(s - 2.0))
        curvature = np.abs(dpsi) / 4.0
        with np.errstate(divide="ignore"):
            v_corner = np.sqrt(self.lateral_accel / curvature)
        self._v_corner = np.minimum(v_corner, self.max_speed)
        self._s: float | None = None

    def reset(self) -> None:
        self._s = None

    def act(self, physics) -> int:
        """The action for the current state of a ``mjdrive`` physics.

        Pure pursuit gives the yaw rate that would reach the look-ahead point; the turning
        actions are chosen when it is large enough, and the brake whenever the speed exceeds
        what the corners ahead allow.
        """
        x, y, yaw = physics.pose()
        v = physics.speed()
        s, _ = self.track.project(x, y, s_hint=self._s)
        self._s = s
        lookahead = float(np.clip(2.0 + 0.3 * v, 2.0, 6.0))
        tx, ty = self.track.point_at(s + lookahead)
        alpha = wrap_angle(np.arctan2(ty - y, tx - x) - yaw)
        # Fastest speed from which the corners ahead can still be reached by braking.
        horizon = np.arange(0, int(v * v / (2 * self.brake_decel)) + 8)
        idx = (np.floor(s).astype(int) + horizon) % len(self._v_corner)
        v_target = float(np.min(np.sqrt(self._v_corner[idx] ** 2 + 2 * self.brake_decel * horizon)))
        desired_rate = 2.0 * max(v, 1.0) * np.sin(alpha) / lookahead
        if abs(alpha) > 1.0 or (v < 3.0 and abs(desired_rate) > 0.8):
            # Hairpin: slow down, then pivot on the spot toward the look-ahead point.
            if v > 1.5:
                return BRAKE
            return TURN_LEFT if alpha > 0 else TURN_RIGHT
        if v > v_target + 0.3:
            return BRAKE
        # A turning action gives the yaw rate of a 3 m circle (at most 6 m/s^2 sideways);
        # alternating it with straight averages out.
        turn_rate = min(v / 3.0, 6.0 / max(v, 1e-6))
        if desired_rate > 0.5 * turn_rate:
            return LEFT
        if desired_rate < -0.5 * turn_rate:
            return RIGHT
        return STRAIGHT


def drive(
    track="paper", max_steps=None, verbose=False, time_limit=None, **controller_kwargs
) -> dict:
    """Drives ``track`` from the fixed start with the controller until goal, crash or limit.

    ``time_limit``: sim seconds (default the task's, start to goal at 4 m/s).

    Returns:
        Summary: ``goal``, ``collision``, ``distance`` (m), ``sim_time`` (s), ``lap_minutes``,
        ``steps``, ``wall_seconds``.
    """
    from mjdrive import suite

    env = suite.load("track", "fixed_start", task_kwargs={"track": track, "time_limit": time_limit})
    controller = PurePursuitController(env.task.track, **controller_kwargs)
    ts = env.reset()
    controller.reset()
    steps = 0
    start = time.perf_counter()
    while not ts.last() and (max_steps is None or steps < max_steps):
        ts = env.step(controller.act(env.physics))
        steps += 1
        if verbose and steps % 500 == 0:
            d = env.task.diagnostics
            print(f"t={d['sim_time']:.0f}s distance={d['distance']:.0f}m speed={d['speed']:.1f}")
    d = env.task.diagnostics
    return {
        "goal": bool(d["goal"]),
        "collision": bool(d["collision"]),
        "distance": float(d["distance"]),
        "sim_time": float(d["sim_time"]),
        "lap_minutes": float(d["sim_time"]) / 60.0,
        "steps": steps,
        "wall_seconds": time.perf_counter() - start,
        "x": float(d["x"]),
        "y": float(d["y"]),
    }


def main(argv=None) -> None:
    """``mjdrive-drive``: the drivability proof — scripted lap from the fixed start."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--track", default="paper", help="shipped track name or CSV path")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    r = drive(args.track, verbose=args.verbose)
    status = "reached the goal" if r["goal"] else ("crashed" if r["collision"] else "stopped")
    print(
        f"{args.track}: {status} after {r['distance']:.1f} m, lap time {r['lap_minutes']:.2f} "
        f"sim min ({r['sim_time']:.1f} s, {r['steps']} steps, {r['wall_seconds']:.1f} s wall)"
    )


if __name__ == "__main__":
    main()
