"""Track files as users write them: exact round trips, header rows, delimiters, clear refusals."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive.centerline import Track, TrackError, load_track

T = np.linspace(0, 2 * np.pi, 48, endpoint=False)
LOOP = np.c_[40 * np.cos(T), 25 * np.sin(T)]


def test_full_lap_track_round_trips_through_csv_by_path(tmp_path):
    """The issue's case: from_points (goal = one full lap) -> save_csv -> load by path."""
    track = Track.from_points(LOOP, 4.0, name="mine")
    assert track.goal_s == track.length
    path = tmp_path / "mine.csv"
    track.save_csv(path)
    again = load_track(str(path))
    assert np.array_equal(again.centerline, track.centerline)
    assert again.goal_s == track.goal_s == again.length
    assert (again.name, again.width, again.checkpoint_spacing, again.wall_thickness) == (
        "mine",
        4.0,
        25.0,
        0.2,
    )


def test_goal_short_of_the_lap_round_trips_exactly(tmp_path):
    track = Track.from_points(LOOP, 3.0, start_xy=(0.0, 25.0), goal_xy=(0.0, -25.0))
    track.save_csv(tmp_path / "t.csv")
    again = Track.from_csv(tmp_path / "t.csv")
    assert again.goal_s == track.goal_s < again.length
    assert np.array_equal(again.centerline, track.centerline)


def test_a_file_written_with_rounded_points_still_loads_as_a_full_lap(tmp_path):
    """Files of the former save_csv: points to 0.1 mm, goal_s = the unrounded lap."""
    track = Track.from_points(LOOP + 1e-5 * np.sin(7 * T)[:, None], 4.0)
    path = tmp_path / "old.csv"
    np.savetxt(
        path,
        track.centerline,
        fmt="%.4f",
        delimiter=",",
        header=f"name: old\nwidth: 4.0\ngoal_s: {track.goal_s:.6f}",
    )
    again = Track.from_csv(path)
    assert again.goal_s == again.length and abs(again.length - track.length) < 1e-2


def test_goal_past_the_lap_is_refused_with_both_numbers(tmp_path):
    path = tmp_path / "far.csv"
    path.write_text("# goal_s: 9999\n" + "\n".join(f"{x},{y}" for x, y in LOOP))
    with pytest.raises(TrackError, match=r"goal_s=9999.0 m is outside \(0, 2"):
        Track.from_csv(path)


def _rows(fmt: str) -> str:
    return "\n".join(fmt.format(x, y) for x, y in LOOP)


@pytest.mark.parametrize(
    "text",
    [
        "x,y\n" + _rows("{},{}"),
        "X,Y\r\n" + _rows("{},{}").replace("\n", "\r\n"),
        '"x","y"\n' + _rows('"{}","{}"'),
        "x_m, y_m\n" + _rows("{} , {}"),
        "\ufeffx,y\n" + _rows("{},{}"),  # a byte-order mark (Excel)
        "x;y\n" + _rows("{};{}"),
        "x\ty\n" + _rows("{}\t{}"),
        "x y\n\n" + _rows("  {}   {}  ") + "\n\n",
        "# my track\nx,y\n" + _rows("{},{}  # a point"),
        "s,x,y\n" + "\n".join(f"{i},{x},{y}" for i, (x, y) in enumerate(LOOP)),
        "y,x\n" + "\n".join(f"{y},{x}" for x, y in LOOP),
        "east,north\n" + _rows("{},{}"),
        _rows("{},{}"),
    ],
    ids=[
        "x,y",
        "X,Y crlf",
        "quoted",
        "x_m spaces",
        "bom",
        "semicolon",
        "tab",
        "spaces",
        "comments",
        "s,x,y",
        "y,x",
        "two named",
        "no header",
    ],
)
def test_common_csv_shapes_load_the_same_points(tmp_path, text):
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8")
    assert np.allclose(Track.from_csv(path).centerline, LOOP)


@pytest.mark.parametrize(
    "text, message",
    [
        ("a,b,c\n" + _rows("{},{},0"), "names no 'x' and 'y' columns"),
        ("x,y\n" + _rows("{},{}") + "\nhello,world", "line 50"),
        (_rows("{},{}") + "\n1,2,3", "line 49: 3 cells"),
        ("x,y\n", "no 'x,y' rows"),
        ("", "no 'x,y' rows"),
        ("x,y\n" + _rows("{},{}").replace("40.0,0.0", "40.0,"), "line 2"),
    ],
)
def test_garbage_is_refused_naming_the_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TrackError, match=message):
        Track.from_csv(path)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"width": "4"}, "width must be a positive number"),
        ({"width": True}, "width"),
        ({"checkpoint_spacing": None}, "checkpoint_spacing"),
        ({"start_xy": (1.0, float("nan"))}, "start_xy"),
        ({"goal_xy": "here"}, "goal_xy"),
        ({"name": "two\nlines"}, "track name"),
        ({"points": LOOP + 5e6}, "shift the track near the origin"),
        ({"width": 1e-6}, None),  # hair-thin but drivable: builds (once ran out of memory)
    ],
)
def test_from_points_arguments_checked_by_name(kwargs, message):
    args = {"points": LOOP, "width": 4.0, **kwargs}
    if message is None:
        Track.from_points(**args)
        return
    with pytest.raises(TrackError, match=message):
        Track.from_points(**args)
