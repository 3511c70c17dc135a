"""What makes a track hard, measured on its centerline: its tightest radius and how many
hairpins, corners and chicane S-bends it has per km (docs/TRACKS.md, *Procedural tracks*).

Pure numpy, from the polyline alone, so it measures a shipped track as it does a generated one.
"""

from __future__ import annotations

import numpy as np

from mjdrive.centerline import Track

__all__ = ["track_stats"]


def track_stats(track: Track) -> dict[str, float]:
    """What makes a track hard, measured on its centerline polyline: the loop's length (m),
    the tightest turn's radius (m, ``Track.min_turn_radius``), and per km the hairpins
    (bends of 170 degrees or more), the corners (bends of 60 degrees or more, hairpins
    included) and the chicanes' S-bends (two bends of 15-40 degrees in a row, turning
    opposite ways). A bend is a run of vertices turning one way, with no segment longer than
    4 m (a straight) between them.
    """
    closed = track.closed
    seg = np.diff(closed, axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.mod(heading - np.roll(heading, 1) + np.pi, 2 * np.pi) - np.pi  # at vertex i
    long = track.segment_lengths > 4.0
    bends, total = [], 0.0
    for i in range(len(turn)):
        t = float(turn[i]) if abs(turn[i]) > 1e-9 else 0.0
        if total and (t == 0.0 or np.sign(t) != np.sign(total) or long[i - 1]):
            bends.append(total)
            total = 0.0
        total += t
    if total:
        bends.append(total)
    size = np.degrees(np.abs(bends))
    small = (size >= 15) & (size <= 40)
    s_bends, i = 0, 0
    while i + 1 < len(bends):
        pair = small[i] and small[i + 1] and np.sign(bends[i]) != np.sign(bends[i + 1])
        s_bends += int(pair)
        i += 2 if pair else 1
    km = track.length / 1000.0
    return {
        "length": float(track.length),
        "min_radius": float(track.min_turn_radius()),
        "hairpins_per_km": float(np.sum(size >= 170)) / km,
        "corners_per_km": float(np.sum(size >= 60)) / km,
        "chicane_bends_per_km": s_bends / km,
    }
