"""The shipped tracks beyond the paper's: files up to date, geometry valid, drivable.

Every ``models/tracks/<name>.csv`` must load, pass ``check_drivable``, equal what
``mjdrive.track_designs`` draws, and have a committed MJCF equal to a fresh
``mjdrive.scene.track_mjcf``. The scripted pure-pursuit controller must drive each new track
start to goal without a collision (the long ones are marked slow, ~10-20 s each).
"""

import numpy as np
import pytest

from mjdrive import assets, track_designs
from mjdrive.centerline import load_track
from mjdrive.controllers import drive
from mjdrive.scene import track_mjcf

SHIPPED = assets.track_names()
NEW_TRACKS = ("paper_mirror", "spiral", "technical")
MAP_W, MAP_H = track_designs.PAPER_MAP


def test_the_new_tracks_are_shipped_and_designed():
    assert set(NEW_TRACKS) <= set(SHIPPED)
    assert set(SHIPPED) == set(track_designs.designs())


@pytest.mark.parametrize("name", SHIPPED)
def test_track_loads_and_is_drivable_geometry(name):
    track = load_track(name)
    assert track.name == name
    track.check_drivable()  # raises TrackError on folds or overlaps
    assert 0 < track.goal_s <= track.length + 1e-6
    assert track.width == 4.0
    # r = 3 m arcs drawn as 15-degree polygons have an effective radius of ~2.97 m.
    assert track.min_turn_radius() >= 2.95


@pytest.mark.parametrize("name", SHIPPED)
def test_csv_matches_its_design(name):
    """`python -m mjdrive.track_designs` would not change the committed CSV."""
    design = track_designs.designs()[name]
    shipped = load_track(name)
    np.testing.assert_allclose(shipped.centerline, design.centerline, atol=1e-4)
    assert shipped.goal_s == pytest.approx(design.goal_s, abs=1e-5)


@pytest.mark.parametrize("name", SHIPPED)
def test_committed_mjcf_is_up_to_date(name):
    """`python -m mjdrive.scene --all` would not change the committed MJCF."""
    committed = assets.track_xml(name).read_text(encoding="utf-8")
    assert track_mjcf(load_track(name)) == committed, (
        f"models/tracks/{name}.xml is stale: run `python -m mjdrive.scene {name}`"
    )


@pytest.mark.parametrize("name", [n for n in SHIPPED if n != "oval"])
def test_map_sized_tracks_fit_the_paper_map(name):
    track = load_track(name)
    half = track.width / 2 + track.wall_thickness
    for wall in (track.left_wall, track.right_wall):
        assert wall.min() >= -half and wall[:, 0].max() <= MAP_W + half
        assert wall[:, 1].max() <= MAP_H + half


def test_paper_mirror_is_the_mirrored_paper_track():
    paper, mirror = load_track("paper"), load_track("paper_mirror")
    assert mirror.length == pytest.approx(paper.length, abs=1e-3)
    assert mirror.goal_s == pytest.approx(paper.goal_s, abs=1e-3)
    np.testing.assert_allclose(mirror.start_xy, (MAP_W - 270.0, 196.0), atol=1e-6)
    np.testing.assert_allclose(mirror.goal_xy, (MAP_W - 105.0, 196.0), atol=0.01)
    # Same driving order: the point at every arc length is the mirror image.
    s = np.linspace(0.0, paper.length, 400, endpoint=False)
    p, m = paper.point_at(s), mirror.point_at(s)
    np.testing.assert_allclose(m[:, 0], MAP_W - p[:, 0], atol=1e-3)
    np.testing.assert_allclose(m[:, 1], p[:, 1], atol=1e-3)


def test_new_track_lengths():
    assert 5000 <= load_track("spiral").goal_s <= 7000
    assert 1000 <= load_track("technical").goal_s <= 2000


def _assert_drives(name):
    result = drive(name)
    assert result["goal"] and not result["collision"], result
    assert result["distance"] >= load_track(name).goal_s - 1.0
    print(f"{name}: lap {result['lap_minutes']:.2f} sim min, {result['distance']:.0f} m")


@pytest.mark.parametrize("name", ["technical", "oval"])
def test_scripted_controller_drives_the_short_tracks(name):
    _assert_drives(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_mirror", "spiral"])
def test_scripted_controller_drives_the_long_tracks(name):
    _assert_drives(name)
