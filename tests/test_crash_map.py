"""The crash map: per-bin entries and failures of training episodes, and what they imply."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from mjdrive.analysis import crash_bins
from mjdrive.analysis import crash_map as cmap
from mjdrive.centerline import load_track


def _row(start, distance, collision=0, r_col=0.0, episode=1):
    return {
        "episode": str(episode),
        "start_arc_length": str(start),
        "distance": str(distance),
        "collision": str(collision),
        "r_col": str(r_col),
    }


def test_counts_entries_crashes_stalls_and_wraps_around_the_loop():
    track = load_track("oval")  # 174 m loop -> 7 bins of 25 m
    rows = [
        _row(0.0, 60.0, collision=1, r_col=-100),  # bins 0, 1, 2; crash in 2
        _row(170.0, 10.0, collision=1, r_col=-100),  # bins 6, 0 (wraps); crash in 0
        _row(30.0, 30.0, collision=0, r_col=-100),  # bins 1, 2; stall in 2
        _row(100.0, 74.0),  # bins 4, 5, 6; goal, no failure
    ]
    m = crash_bins.crash_map(rows, track, bin_m=25.0)
    assert len(m.entries) == 7 and m.edges[-1] == pytest.approx(track.length)
    assert m.entries.tolist() == [2, 2, 2, 0, 1, 1, 2]
    assert m.crashes.tolist() == [1, 0, 1, 0, 0, 0, 0]
    assert m.stalls.tolist() == [0, 0, 1, 0, 0, 0, 0]
    assert m.hazard[0] == pytest.approx(0.5) and m.hazard[2] == pytest.approx(1.0)
    assert math.isnan(m.hazard[3])  # nothing entered bin 3
    assert math.isnan(m.traversal_probability(track.length))  # a bin without data
    assert m.traversal_probability(50.0) == pytest.approx(0.5 * 1.0)  # bins 0 and 1
    feats = m.by_feature()
    assert sum(f["failures"] for f in feats.values()) == 3
    assert sum(f["failure_share"] for f in feats.values()) == pytest.approx(1.0)


def test_labels_follow_the_turn_of_the_centerline():
    track = load_track("paper")
    edges = np.arange(0.0, 2000.0, 25.0)
    labels, turns = crash_bins.feature_labels(track, edges)
    for lab, turn in zip(labels, turns, strict=True):
        expected = "hairpin" if turn >= 150 else "corner" if turn >= 30 else "straight"
        assert lab == expected
    # The paper track's first 2 km hold long straights and its first r = 3 m hairpins.
    assert {"straight", "hairpin"} <= set(labels)


def test_cli_reports_a_run_and_refuses_a_folder_without_metrics(tmp_path, capsys):
    run = tmp_path / "oval-dynamic-s0"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"track": "oval"}))
    rows = [
        _row(s, 30.0 + s % 50, collision=int(s % 3 == 0), r_col=-100 * (s % 3 == 0), episode=i + 1)
        for i, s in enumerate(range(0, 174, 7))
    ]
    with open(run / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(run / "eval.csv", "w", newline="") as f:
        f.write("episode,distance,completed\n5,40.0,0\n10,174.0,1\n")
    out_json = tmp_path / "map.json"
    assert cmap.main([str(run), "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "P(one episode from the fixed start reaches the goal)" in text
    assert "ended short of the goal: 1" in text
    report = json.loads(out_json.read_text())[0]
    assert report["episodes"] == len(rows) and 0.0 <= report["traversal_probability"] <= 1.0

    assert cmap.main([str(run), "--episodes", "1", "5"]) == 0
    assert "training episodes 1-5 (5)" in capsys.readouterr().out
    assert cmap.main([str(run), "--episodes", "900", "901"]) == 2
    assert "no episodes in 900..901" in capsys.readouterr().err

    empty = tmp_path / "empty"
    empty.mkdir()
    assert cmap.main([str(empty)]) == 2
    assert "metrics.csv not found" in capsys.readouterr().err


def test_bad_bin_length_is_refused():
    with pytest.raises(ValueError, match="bin_m must be > 0"):
        crash_bins.crash_map([], load_track("oval"), bin_m=0.0)


def test_numeric_fields_count_like_csv_strings():
    track = load_track("oval")
    as_text = crash_bins.crash_map([_row(0.0, 60.0), _row(0.0, 30.0, 1, -100)], track)
    as_numbers = crash_bins.crash_map(
        [
            {"start_arc_length": 0.0, "distance": 60.0, "collision": 0, "r_col": 0.0},
            {"start_arc_length": 0.0, "distance": 30.0, "collision": 1, "r_col": -100.0},
        ],
        track,
    )
    assert as_numbers.crashes.tolist() == as_text.crashes.tolist() == [0, 1, 0, 0, 0, 0, 0]


def test_crash_side_is_inner_or_outer_wall_of_the_turn():
    track = load_track("oval")  # 40 m straight, then a left half circle (r = 15 m: "hairpin")
    s = 40.0 + 15.0 * math.pi / 2  # the middle of the first turn
    centre = track.point_at(s)
    heading = float(track.heading_at(s))
    left = np.array([-math.sin(heading), math.cos(heading)])

    def crash(offset, speed):
        x, y = centre + offset * left
        return {
            "x": x,
            "y": y,
            "collision": 1,
            "speed": speed,
            "start_arc_length": 0.0,
            "distance": s,
            "r_col": -100.0,
        }

    rows = [
        crash(1.5, 6.0),
        crash(1.5, 8.0),
        crash(-1.5, 10.0),
        {**crash(0.0, 1.0), "collision": 0},
    ]  # a stall: no side, no speed
    m = crash_bins.crash_map(rows, track, bin_m=25.0)
    sides = crash_bins.crash_sides(rows, track, m)
    assert sides == {
        "hairpin": {
            "inner": 2,
            "outer": 1,
            "collisions": 3,
            "mean_speed": pytest.approx(8.0),
            "max_speed": 10.0,
        }
    }


def test_greedy_episodes_are_crash_map_rows():
    from mjdrive.analysis.generalization import range_heuristic_policy

    rows = crash_bins.greedy_episodes(range_heuristic_policy, "oval", 3, seed=1)
    assert len(rows) == 3
    starts = {round(r["start_arc_length"], 3) for r in rows}
    assert len(starts) == 3  # dynamic starts: each episode somewhere else
    for r in rows:
        assert r["distance"] >= 0 and r["speed"] >= 0
        assert r["r_col"] == (-1.0 if r["collision"] or r["stalled"] else 0.0)
    m = crash_bins.crash_map(rows, load_track("oval"), bin_m=25.0)
    assert int(m.crashes.sum()) == sum(r["collision"] for r in rows)
    with pytest.raises(ValueError, match="at least 1"):
        crash_bins.greedy_episodes(range_heuristic_policy, "oval", 0)
