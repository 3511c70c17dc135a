"""Centerline geometry: lengths, projection round trips, validation of bad tracks."""

import numpy as np
import pytest

from mjdrive import assets
from mjdrive.centerline import Track, TrackError, load_track, wrap_angle
from mjdrive.track_designs import PAPER_LENGTH, designs


def test_paper_track_length_matches_the_paper():
    track = load_track("paper")
    assert abs(track.goal_s - PAPER_LENGTH) / PAPER_LENGTH < 0.005
    xs, ys = track.centerline.T
    walls = np.vstack([track.left_wall, track.right_wall])
    assert walls[:, 0].min() >= 0 and walls[:, 0].max() <= 300
    assert walls[:, 1].min() >= 0 and walls[:, 1].max() <= 200


def test_paper_start_and_goal_are_the_papers_points_on_the_top_lane():
    track = load_track("paper")
    assert np.allclose(track.start_xy, (270, 196))
    assert np.allclose(track.goal_xy, (105, 196), atol=1e-3)


def test_shipped_csvs_match_their_designs():
    for name, design in designs().items():
        shipped = load_track(name)
        assert np.allclose(shipped.centerline, design.centerline, atol=1e-3), name
        assert shipped.goal_s == pytest.approx(design.goal_s, abs=1e-3)


@pytest.mark.parametrize("name", ["paper", "oval"])
def test_project_round_trips_point_at(name):
    track = load_track(name)
    rng = np.random.default_rng(0)
    for s in rng.uniform(0, track.length, 200):
        lateral = rng.uniform(-1.5, 1.5)
        x, y, yaw = track.start_pose(s, lateral)
        s2, lat2 = track.project(x, y, s_hint=s)
        assert track.forward_distance(s, s2) == pytest.approx(0.0, abs=0.35)
        assert lat2 == pytest.approx(lateral, abs=0.05)
        # Without a hint the nearest lane is found.
        s3, _ = track.project(x, y)
        assert abs(track.forward_distance(s, s3)) < 0.35


def test_checkpoints_are_spaced_as_asked_and_ordered():
    track = load_track("paper")
    gaps = np.diff(track.checkpoint_s)
    assert np.allclose(gaps, gaps[0])
    assert 20 <= gaps[0] <= 50
    assert track.checkpoint_s[0] == 0.0


def test_wrap_angle_is_in_half_open_interval():
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.5, -7.0]))
    assert np.all(a > -np.pi) and np.all(a <= np.pi)
    assert a[0] == pytest.approx(np.pi) and a[1] == pytest.approx(np.pi)


def test_user_centerline_through_the_public_api():
    theta = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    pts = np.stack([30 * np.cos(theta), 20 * np.sin(theta)], axis=1)
    track = Track.from_points(pts, 4.0, name="ellipse")
    assert track.length == pytest.approx(2 * np.pi * np.sqrt((30**2 + 20**2) / 2), rel=0.03)


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((2, 2)), "at least 3"),
        (np.ones((5, 3)), "shape"),
        (np.array([[0, 0], [1, np.nan], [2, 0]]), "NaN"),
        ([["a", "b"], ["c", "d"], ["e", "f"]], "array of numbers"),
    ],
)
def test_malformed_centerlines_raise_clear_errors(points, message):
    with pytest.raises(TrackError, match=message):
        Track.from_points(points, 4.0)


def test_self_intersecting_centerline_is_rejected():
    # A figure eight crosses itself in the middle.
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    pts = np.stack([60 * np.sin(t), 30 * np.sin(t) * np.cos(t)], axis=1)
    with pytest.raises(TrackError, match="overlaps itself"):
        Track.from_points(pts, 4.0)


def test_too_tight_turn_is_rejected():
    pts = np.array([[0, 0], [10, 0], [10, 1.0], [0, 1.0]])
    with pytest.raises(TrackError):
        Track.from_points(pts, 4.0)


def test_bad_track_files_and_names(tmp_path):
    with pytest.raises(TrackError, match="does not exist"):
        load_track(str(tmp_path / "missing.csv"))
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\nhello,world\n")
    with pytest.raises(TrackError, match="not a CSV"):
        load_track(str(bad))
    with pytest.raises(ValueError, match="unknown track 'nope'"):
        load_track("nope")
    assert "paper" in assets.track_names()


def test_csv_round_trip(tmp_path):
    track = load_track("oval")
    path = tmp_path / "oval_copy.csv"
    track.save_csv(path)
    again = Track.from_csv(path)
    assert np.allclose(again.centerline, track.centerline, atol=1e-3)
    assert again.width == track.width and again.goal_s == pytest.approx(track.goal_s, abs=1e-3)
