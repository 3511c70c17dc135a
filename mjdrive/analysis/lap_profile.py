"""Where a lap's time goes: speed along the track against the car's bound, and the actions used.

The paper's fine-tuning cut its lap by 43 %; ours does not (issue "the paper's third
result"). Before choosing a lever (a longer horizon, a lower learning rate, more of the hard
sections) one has to know where a lap loses its time: on the straights (the car never reaches
top speed), at the hairpins (it brakes early or turns in place), or everywhere. This drives
each policy greedily from the fixed start, records the speed, the arc length and the action
of every control step, and sets them against

* the fastest speed the car could have there (:func:`mjdrive.speed_bound.speed_profile`
  on the centerline's curvature; ``--measured``: at the limits the car achieves), and
* the scripted pure-pursuit driver (:mod:`mjdrive.controllers`) over the same seven actions.

Per track feature (the bins of :func:`mjdrive.analysis.crash_bins.feature_labels`: straights,
corners, hairpins) it reports the time spent, the bound's time there, the time lost, the mean
speed and the share of each action; the figure shows the speed profiles and an action strip.

    python -m mjdrive.analysis.lap_profile --policy pretrained:paper-dynamic --track paper \\
        --figure lap_profile.png --json lap_profile.json
    python -m mjdrive.analysis.lap_profile --policy first=runs/a/best.pt \\
        --policy final=runs/b/best.pt
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field

import numpy as np

from mjdrive.analysis.crash_bins import FEATURES, bin_edges, feature_labels
from mjdrive.car import ACTION_NAMES
from mjdrive.centerline import Track, load_track
from mjdrive.evaluation import ScriptedPolicy, load_policy, make_env
from mjdrive.speed_bound import centerline_curvature, speed_profile

__all__ = ["Lap", "drive_lap", "bound_profile", "feature_table", "plot_laps", "main"]

#: Actions that are not "drive forward": what a fast lap uses little of.
BRAKE, IN_PLACE, REVERSE = ("brake",), ("turn_left", "turn_right"), ("reverse",)


@dataclass
class Lap:
    """One greedy episode from the fixed start, step by step (arrays of equal length)."""

    label: str
    progress: np.ndarray  # m from the start along the centerline, after each step
    arc_length: np.ndarray  # m on the loop, after each step
    speed: np.ndarray  # m/s over each step
    action: np.ndarray  # int action of each step
    dt: float  # control step (s)
    completed: bool
    lap_min: float  # sim minutes of the episode (the lap time when completed)
    distance: float
    extra: dict = field(default_factory=dict)


def drive_lap(
    policy, track: str, label: str, seed: int = 0, time_limit: float | None = None
) -> Lap:
    """Drive ``policy`` (``obs -> action``, or ``"scripted"``) greedily from the fixed start."""
    env_kw = {} if time_limit is None else {"time_limit": float(time_limit)}
    env = make_env(track, "fixed", environment_kwargs=env_kw, seed=seed)
    try:
        if policy == "scripted":
            policy = ScriptedPolicy(env, track)
        if hasattr(policy, "reset"):
            policy.reset()
        obs, info = env.reset()
        cols: dict[str, list] = {"progress": [], "arc_length": [], "speed": [], "action": []}
        done = False
        while not done:
            action = policy(obs)
            if np.ndim(action) != 0:
                raise ValueError(
                    f"{label}: lap_profile counts discrete actions; this policy returned "
                    f"{np.shape(action)}-shaped ones (a continuous task): use a discrete policy"
                )
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            cols["action"].append(int(action))
            for key in ("progress", "arc_length", "speed"):
                cols[key].append(float(info[key]))
        dt = float(env.dm_env.control_timestep())
    finally:
        env.close()
    arrays = {k: np.asarray(v) for k, v in cols.items()}
    return Lap(
        label=label,
        progress=arrays["progress"],
        arc_length=arrays["arc_length"],
        speed=arrays["speed"],
        action=arrays["action"],
        dt=dt,
        completed=bool(info["goal"]),
        lap_min=float(info["sim_time"]) / 60.0,
        distance=float(info["distance"]),
    )


def bound_profile(track: Track, measured: bool = False, ds: float = 0.25):
    """Arc lengths from the start and the car's fastest speed there (m/s)."""
    limits = {}
    if measured:
        from mjdrive.analysis.car_limits import measure

        lim = measure()
        limits = {
            "acceleration": lim.acceleration,
            "deceleration": lim.deceleration,
            "lateral_acceleration": lim.lateral_acceleration,
        }
    s, kappa = centerline_curvature(track, ds)
    return s, speed_profile(kappa, ds, **limits)


def _bound_seconds(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Seconds the bound spends on each interval [s[i], s[i+1])."""
    return np.diff(s) / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)


def feature_table(lap: Lap, track: Track, bound: tuple, bin_m: float = 25.0) -> list[dict]:
    """Per feature (straight, corner, hairpin): time, bound time, speed and action shares.

    Steps are assigned to the feature of the bin their arc length falls in; the bound's time
    is over the same bins, up to the distance the lap reached (a crashed lap is compared
    with the bound over the part it drove).
    """
    edges = bin_edges(track, bin_m)
    labels, _ = feature_labels(track, edges)

    def bin_of(arc):
        return np.clip(np.searchsorted(edges, arc, side="right") - 1, 0, len(labels) - 1)

    step_feature = np.asarray(labels)[bin_of(lap.arc_length % track.length)]
    s, v = bound
    reached = s[1:] <= lap.distance
    bound_feature = np.asarray(labels)[bin_of(s[:-1] % track.length)]
    bound_t = _bound_seconds(s, v)
    rows = []
    for name, _ in FEATURES[::-1]:
        mask = step_feature == name
        n = int(mask.sum())
        acts = lap.action[mask]
        share = {
            a: float(np.mean(acts == i)) if n else float("nan") for i, a in enumerate(ACTION_NAMES)
        }
        time_s = n * lap.dt
        b_time = float(bound_t[(bound_feature == name) & reached].sum())
        rows.append(
            {
                "feature": name,
                "steps": n,
                "time_s": time_s,
                "bound_time_s": b_time,
                "time_lost_s": time_s - b_time,
                "mean_speed": float(lap.speed[mask].mean()) if n else float("nan"),
                "brake": sum(share[a] for a in BRAKE),
                "in_place": sum(share[a] for a in IN_PLACE),
                "reverse": sum(share[a] for a in REVERSE),
                "actions": share,
            }
        )
    return rows


def plot_laps(laps: list[Lap], tables: list[list[dict]], track: Track, bound: tuple, path: str,
              bin_m: float = 25.0) -> None:  # fmt: skip
    """Speed against distance from the start for every lap and the bound; beside it, each
    lap's action shares per feature (``tables``: :func:`feature_table` of each lap)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bars) = plt.subplots(
        1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [3, 1]}
    )  # fmt: skip
    edges = bin_edges(track, bin_m)
    labels, _ = feature_labels(track, edges)
    for a, b, name in zip(edges[:-1], edges[1:], labels, strict=True):
        if name != "straight":
            ax.axvspan(a, b, color="0.88" if name == "corner" else "0.75", lw=0)
    s, v = bound
    ax.plot(s, v, color="k", lw=0.8, label="the car's bound (lap_bound)")
    for lap in laps:
        ax.plot(lap.progress, lap.speed, lw=0.7, label=f"{lap.label}: {_lap_text(lap)}")
    ax.set_xlabel("distance from the fixed start along the centerline (m)")
    ax.set_ylabel("speed over the control step (m/s)")
    ax.set_title(f"{track.name}: speed along the track (light grey: corners, grey: hairpins)")
    ax.legend(loc="upper right", fontsize=8)
    cmap = plt.get_cmap("tab10")
    names = [f"{lap.label}\n{r['feature']}" for lap, rows in zip(laps, tables, strict=True)
             for r in rows]  # fmt: skip
    shares = np.array([[r["actions"][a] for a in ACTION_NAMES] for rows in tables for r in rows])
    left = np.zeros(len(names))
    for i, action in enumerate(ACTION_NAMES):
        bars.barh(names, shares[:, i], left=left, color=cmap(i), label=action)
        left += np.nan_to_num(shares[:, i])
    bars.invert_yaxis()
    bars.tick_params(axis="y", labelsize=7)
    bars.set_xlim(0, 1)
    bars.set_xlabel("share of the control steps")
    bars.set_title("actions per feature")
    bars.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, -0.55), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def _lap_text(lap: Lap) -> str:
    return f"lap {lap.lap_min:.2f} min" if lap.completed else f"crashed at {lap.distance:.0f} m"


def _parse_policy(text: str) -> tuple[str, str]:
    label, sep, source = text.partition("=")
    return (label, source) if sep else (text, text)


def _print_table(lap: Lap, rows: list[dict]) -> None:
    print(
        f"\n{lap.label}: {_lap_text(lap)}" + (f" ({lap.distance:.0f} m)" if lap.completed else "")
    )
    print("feature    time (s)  bound (s)  lost (s)  mean v (m/s)  brake  in place  reverse")
    for r in rows:
        print(
            f"{r['feature']:<9} {r['time_s']:>9.1f} {r['bound_time_s']:>10.1f} "
            f"{r['time_lost_s']:>9.1f} {r['mean_speed']:>13.2f} {r['brake']:>6.1%} "
            f"{r['in_place']:>9.1%} {r['reverse']:>8.1%}"
        )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--policy", action="append", default=[], metavar="[LABEL=]SOURCE",
        help="pretrained:NAME, a checkpoint .pt or run folder; repeat to compare laps",
    )  # fmt: skip
    p.add_argument("--track", default="paper", help="track name or centerline CSV")
    p.add_argument("--no-scripted", action="store_true", help="leave out the scripted driver")
    p.add_argument("--measured", action="store_true", help="the bound at the car's measured limits")
    p.add_argument("--seed", type=int, default=0, help="the env seed of every drive")
    p.add_argument("--bin-m", type=float, default=25.0, help="feature bin length (m)")
    p.add_argument("--figure", help="write the speed-profile figure (PNG) here")
    p.add_argument("--json", help="write the laps' tables here")
    a = p.parse_args(argv)
    if not a.policy and a.no_scripted:
        p.error("nothing to drive: give --policy or drop --no-scripted")
    if a.bin_m <= 0:
        p.error(f"--bin-m must be > 0 (got {a.bin_m})")
    try:
        track = load_track(a.track)
        sources = [_parse_policy(t) for t in a.policy]
        laps = [drive_lap(load_policy(src), a.track, label, a.seed) for label, src in sources]
    except (ValueError, OSError) as exc:
        print(f"lap_profile: error: {exc}", file=sys.stderr)
        return 2
    if not a.no_scripted:
        laps.append(drive_lap("scripted", a.track, "scripted", a.seed))
    bound = bound_profile(track, a.measured)
    bound_min = float(_bound_seconds(*bound).sum()) / 60.0
    print(f"{track.name}: the car's bound is a {bound_min:.2f}-min lap")
    out = {
        "track": track.name,
        "bound_lap_min": bound_min,
        "measured_limits": a.measured,
        "laps": [],
    }
    tables = [feature_table(lap, track, bound, a.bin_m) for lap in laps]
    for lap, rows in zip(laps, tables, strict=True):
        _print_table(lap, rows)
        out["laps"].append(
            {"label": lap.label, "completed": lap.completed, "lap_min": lap.lap_min,
             "distance": lap.distance, "features": rows}
        )  # fmt: skip
    if a.figure:
        plot_laps(laps, tables, track, bound, a.figure, a.bin_m)
        print(f"wrote {a.figure}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
