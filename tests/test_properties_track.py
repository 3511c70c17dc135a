"""Property-based tests (Hypothesis) of centerline input: a Track or a TrackError, nothing else.

Random centerlines — smooth loops, random polygons, figure-eights (self-crossing), with
duplicated points, NaN / inf, huge and tiny scales and widths, random starts and goals —
either build a :class:`Track` that passes ``check_drivable`` and round-trips through
``save_csv`` / ``from_csv`` exactly, or raise :class:`TrackError`. Any other exception is a
bug. Example counts: 150 centerlines, 100 malformed point inputs, 150 CSV texts.
"""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mjdrive.centerline import Track, TrackError

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(allow_nan=False, allow_infinity=False)
anything_float = st.floats(allow_nan=True, allow_infinity=True)


@st.composite
def loops(draw) -> np.ndarray:
    """A closed centerline: mostly plausible loops, some garbage, then random damage."""
    kind = draw(st.sampled_from(["smooth", "smooth", "smooth", "polygon", "eight"]))
    n = draw(st.integers(3, 90) if kind != "smooth" else st.integers(8, 90))
    # half plausible (20 m .. 2 km), half from 1e-6 m to 1e6 m
    scale = draw(st.one_of(st.floats(20, 2000), st.integers(-6, 6).map(lambda e: 10.0**e)))
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    if kind == "smooth":  # a star-shaped loop: radius 1 + sum of a few harmonics
        r = np.ones(n)
        for k in range(2, 5):
            r += draw(st.floats(0, 0.15)) * np.cos(k * t + draw(st.floats(0, 6.3)))
        pts = np.c_[r * np.cos(t), draw(st.floats(0.4, 1.0)) * r * np.sin(t)]
    elif kind == "eight":  # a lemniscate: crosses itself at the origin
        pts = np.c_[np.sin(t), np.sin(t) * np.cos(t)]
    else:
        pts = np.array(
            draw(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=40))
        )
    offset = draw(st.sampled_from([0.0, 0.0, 0.0, 1e3, -5e5, 2e6]))  # sometimes far away
    pts = pts * scale + np.array([offset, -offset / 3])
    if draw(st.booleans()):
        pts = pts[::-1]
    damage = draw(
        st.sampled_from(["none", "none", "none", "duplicate", "repeat_first", "nonfinite"])
    )
    if damage == "duplicate":
        i = draw(st.integers(0, len(pts) - 1))
        pts = np.insert(pts, i, pts[i], axis=0)
    elif damage == "repeat_first":
        pts = np.vstack([pts, pts[:1]])
    elif damage == "nonfinite":
        i = draw(st.integers(0, len(pts) - 1))
        pts = pts.copy()
        pts[i, draw(st.integers(0, 1))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    return pts


widths = st.one_of(
    st.floats(1, 10),
    st.floats(-5, 1e4),
    st.integers(-6, 6).map(lambda e: 10.0**e),
    st.sampled_from([0.0, math.nan, math.inf, -math.inf]),
)
optional_xy = st.one_of(
    st.none(),
    st.none(),
    st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    st.tuples(anything_float, anything_float),
)


def _check_track_or_error(build):
    try:
        track = build()
    except TrackError as e:
        event("TrackError: " + re.sub(r"'[^']*'|-?\d[\d.e+-]*", "_", str(e))[:50])
        return None
    event("built a Track")
    track.check_drivable()  # passes again
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.csv"
        track.save_csv(path)
        again = Track.from_csv(path)
    assert np.array_equal(again.centerline, track.centerline)
    for attr in ("name", "width", "goal_s", "checkpoint_spacing", "wall_thickness"):
        assert getattr(again, attr) == getattr(track, attr), attr
    assert again.length == track.length
    return track


@st.composite
def plausible(draw) -> dict:
    """Arguments a user would pass: a smooth loop of 20 m .. 2 km, a 1-10 m corridor."""
    n = draw(st.integers(8, 90))
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    r = 1 + draw(st.floats(0, 0.15)) * np.cos(3 * t + draw(st.floats(0, 6.3)))
    pts = np.c_[r * np.cos(t), draw(st.floats(0.4, 1.0)) * r * np.sin(t)]
    pts = pts * draw(st.floats(20, 2000)) + np.array([draw(st.floats(-1e3, 1e3)), 0.0])
    xy = st.one_of(st.none(), st.tuples(st.floats(-3e3, 3e3), st.floats(-3e3, 3e3)))
    return dict(
        points=pts,
        width=draw(st.floats(1, 10)),
        start_xy=draw(xy),
        goal_xy=draw(xy),
        checkpoint_spacing=draw(st.floats(1, 50)),
        wall_thickness=draw(st.floats(0.05, 1)),
    )


wild = st.fixed_dictionaries(
    dict(
        points=loops(),
        width=widths,
        start_xy=optional_xy,
        goal_xy=optional_xy,
        checkpoint_spacing=st.one_of(st.just(25.0), st.just(25.0), st.floats(-1, 100)),
        wall_thickness=st.one_of(st.just(0.2), st.just(0.2), st.floats(-1, 2)),
    )
)


@settings(max_examples=150, **SETTINGS)
@given(kwargs=st.one_of(plausible(), wild))
def test_random_centerlines_give_a_track_or_a_track_error(kwargs):
    track = _check_track_or_error(lambda: Track.from_points(name="prop", **kwargs))
    if track is not None:
        assert 0 < track.goal_s <= track.length
        assert track.min_turn_radius() >= track.width / 2


@settings(max_examples=100, **SETTINGS)
@given(
    points=st.one_of(
        hnp.arrays(
            np.float64,
            hnp.array_shapes(min_dims=0, max_dims=3, max_side=6),
            elements=anything_float,
        ),
        st.lists(
            st.lists(st.one_of(finite, st.text(max_size=3), st.none()), max_size=3), max_size=6
        ),
        st.text(max_size=10),
        st.none(),
        st.integers(),
        st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    ),
    width=st.one_of(
        finite, st.text(max_size=3), st.none(), st.booleans(), st.lists(finite, max_size=2)
    ),
)
def test_malformed_points_and_widths_raise_track_error(points, width):
    _check_track_or_error(lambda: Track.from_points(points, width))


ROW = st.one_of(
    st.tuples(finite, finite).map(lambda p: f"{p[0]!r},{p[1]!r}"),
    st.tuples(st.floats(-100, 100), st.floats(-100, 100)).map(lambda p: f"{p[0]:.3f}; {p[1]:.3f}"),
    st.sampled_from(
        [
            "x,y",
            "X;Y",
            '"x","y"',
            "x_m, y_m",
            "s,x,y",
            "# a comment",
            "# width: 4",
            "# goal_s: 5",
            "# width: wide",
            "",
            "   ",
            "1,2,3",
            "nan,1",
            "hello,world",
            "1",
            "1,,2",
            "\t",
            "inf,-inf",
        ]
    ),
    st.text(max_size=12),
)


@st.composite
def csv_texts(draw) -> str:
    """Random CSV texts: a real loop's rows with random headers, comments and garbage mixed in."""
    n = draw(st.integers(6, 40))
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = [f"{30 * math.cos(a)!r},{20 * math.sin(a)!r}" for a in t]
    for _ in range(draw(st.integers(0, 4))):
        rows.insert(draw(st.integers(0, len(rows))), draw(ROW))
    return "\n".join(rows) + draw(st.sampled_from(["", "\n", "\r\n"]))


@settings(max_examples=150, **SETTINGS)
@given(text=csv_texts())
def test_random_csv_files_give_a_track_or_a_track_error(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "c.csv"
        path.write_text(text, encoding="utf-8")
        _check_track_or_error(lambda: Track.from_csv(path))


@pytest.mark.parametrize("junk", ["1,2,3", "hello,world", "1", "1,,2", "x,y", "nan,1"])
def test_a_bad_row_among_good_ones_is_refused_not_skipped(tmp_path, junk):
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    rows = [f"{30 * math.cos(a)},{20 * math.sin(a)}" for a in t]
    rows.insert(20, junk)
    path = tmp_path / "c.csv"
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(TrackError, match="line 21|NaN"):
        Track.from_csv(path)


def test_properties_reach_real_tracks():
    """Guard against a vacuous property: the argument strategy does build valid tracks."""
    built = []

    @settings(max_examples=60, database=None, derandomize=True, **SETTINGS)
    @given(plausible())
    def probe(kwargs):
        try:
            built.append(Track.from_points(**kwargs))
        except TrackError:
            pass

    probe()
    assert len(built) >= 30
