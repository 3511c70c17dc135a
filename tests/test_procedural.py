"""The procedural track generator: same seed same track (a golden), valid, sized, graded.

    python tests/test_procedural.py --record   # rewrite tests/golden/procgen_tracks.json

Re-recording goes with a version bump of the ``TrackProcgen*`` ids: a changed golden means
the generator makes other tracks from the same seeds.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mjdrive import procedural  # noqa: E402
from mjdrive.procedural import generate_track, settings  # noqa: E402
from mjdrive.track_stats import track_stats  # noqa: E402
from mjdrive.track_validation import DEFAULT_WALL_THICKNESS  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "golden" / "procgen_tracks.json"
#: (seed, kwargs) of the golden tracks.
CASES = [
    (0, {"difficulty": "easy"}),
    (1, {}),
    (7, {"difficulty": "hard"}),
    (1_000_000_003, {"difficulty": 0.3, "length": 600.0, "width": 5.0}),
]


def fingerprint(track) -> dict:
    """What the golden keeps of a track: sizes, the first points and a hash of every point
    rounded to the millimetre (bits that a last-ulp difference of sin/cos cannot move)."""
    rounded = np.round(track.centerline, 3) + 0.0  # + 0.0: no -0.0 in the text
    text = "\n".join(f"{x:.3f},{y:.3f}" for x, y in rounded)
    return {
        "points": len(track.centerline),
        "length": round(track.length, 3),
        "first": rounded[:3].tolist(),
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
    }


def record() -> None:
    cases = [
        {"seed": seed, "kwargs": kw, **fingerprint(generate_track(seed, **kw))}
        for seed, kw in CASES
    ]
    GOLDEN.write_text(json.dumps(cases, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {GOLDEN}")


def test_the_same_seed_and_parameters_give_the_golden_track():
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    assert [(c["seed"], c["kwargs"]) for c in golden] == [(s, kw) for s, kw in CASES]
    for case in golden:
        track = generate_track(case["seed"], **case["kwargs"])
        again = generate_track(case["seed"], **case["kwargs"])
        assert np.array_equal(track.centerline, again.centerline)
        got = fingerprint(track)
        assert got["points"] == case["points"] and got["length"] == pytest.approx(case["length"])
        np.testing.assert_allclose(got["first"], case["first"], atol=1e-3)
        assert got["sha256"] == case["sha256"], f"seed {case['seed']}: another track"


def test_other_seeds_and_parameters_give_other_tracks():
    base = fingerprint(generate_track(5))["sha256"]
    assert fingerprint(generate_track(6))["sha256"] != base
    assert fingerprint(generate_track(5, difficulty=0.6))["sha256"] != base
    # the width moves the centerline only where it widens the grid (the hard tracks' 6 m)
    wider = generate_track(5, width=4.5)
    assert fingerprint(wider)["sha256"] == base and wider.width == 4.5
    hard = fingerprint(generate_track(5, difficulty="hard"))["sha256"]
    assert fingerprint(generate_track(5, difficulty="hard", width=4.5))["sha256"] != hard


@pytest.mark.parametrize("difficulty", ["easy", "medium", "hard"])
@pytest.mark.parametrize("seed", [0, 3])
def test_a_track_is_valid_and_as_long_as_asked(seed, difficulty):
    length = 800.0
    track = generate_track(seed, length=length, difficulty=difficulty)
    s = settings(difficulty)
    track.check_drivable()
    assert length <= track.length <= length + 4 * s.pitch
    assert track.goal_s == track.length  # the goal: one full lap
    # every corner is a quarter circle of the corner radius (drawn in 15-degree chords)
    assert track.min_turn_radius() == pytest.approx(s.corner_radius * np.cos(np.radians(7.5)))
    # the fixed start is on a straight: the heading holds for a cell
    ahead = track.heading_at(np.linspace(0.0, s.pitch - 0.1, 10))
    assert np.ptp(ahead) < 1e-9


@pytest.mark.parametrize("difficulty", ["easy", "hard"])
def test_no_two_stretches_of_corridor_come_closer_than_the_walls_allow(difficulty):
    """Brute force, apart from ``check_drivable``: every pair of centerline points more than
    12 m apart along the loop is at least a corridor and two walls apart in the plane."""
    track = generate_track(11, length=600.0, difficulty=difficulty)
    s = np.arange(0.0, track.length, 0.25)
    pts = track.point_at(s)
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    arc = np.abs(s[:, None] - s[None])
    arc = np.minimum(arc, track.length - arc)
    far = arc > 12.0
    assert dist[far].min() >= track.width + 2 * DEFAULT_WALL_THICKNESS - 1e-6


def test_difficulty_sets_the_radius_the_hairpins_and_the_chicanes():
    def mean_stats(difficulty):
        rows = [track_stats(generate_track(seed, difficulty=difficulty)) for seed in range(6)]
        return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}

    easy, medium, hard = (mean_stats(d) for d in ("easy", "medium", "hard"))
    assert easy["min_radius"] > medium["min_radius"] > hard["min_radius"]
    assert hard["min_radius"] == pytest.approx(3.0, rel=0.01)  # the paper's hairpins
    assert easy["hairpins_per_km"] < medium["hairpins_per_km"] < hard["hairpins_per_km"]
    assert easy["chicane_bends_per_km"] == 0 < medium["chicane_bends_per_km"]
    assert medium["chicane_bends_per_km"] < hard["chicane_bends_per_km"]


def test_settings_are_documented_lines_between_easy_and_hard():
    easy, hard = settings(0.0), settings(1.0)
    assert (easy.corner_radius, hard.corner_radius) == (12.0, 3.0)
    assert easy.hairpin_share < settings(0.5).hairpin_share < hard.hairpin_share
    assert easy.chicane_share == 0.0 < hard.chicane_share
    # a wider corridor keeps the lanes a gap apart: the pitch grows with it
    assert settings(1.0, width=8.0).pitch == pytest.approx(8.0 + 2 * 0.2 + procedural.LANE_GAP)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"seed": -1}, "seed must be an int >= 0"),
        ({"seed": 1.0}, "seed must be an int >= 0"),
        ({"length": 50.0}, "length must be a loop length"),
        ({"length": "long"}, "length must be a loop length"),
        ({"width": 1.0}, "width must be a corridor width"),
        ({"difficulty": 1.5}, "difficulty must be a number in \\[0, 1\\] or one of"),
        ({"difficulty": "brutal"}, "'easy', 'hard', 'medium'"),
        ({"difficulty": True}, "difficulty must be"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    kwargs = {"seed": 0, **kwargs}
    with pytest.raises(ValueError, match=match):
        generate_track(kwargs.pop("seed"), **kwargs)


def test_track_stats_on_a_shipped_track():
    from mjdrive import load_track

    stats = track_stats(load_track("technical"))
    assert stats["min_radius"] == pytest.approx(2.97, abs=0.01)
    # ten lanes joined by nine r = 3 m hairpins (technical_points' docstring)
    assert stats["hairpins_per_km"] * stats["length"] / 1000 == pytest.approx(9)


def test_the_docs_figure_draws_a_row_per_difficulty(tmp_path):
    pytest.importorskip("matplotlib")
    import imageio.v3 as iio

    from mjdrive.analysis.procgen_tracks import plot_procgen_tracks

    path = plot_procgen_tracks(tmp_path / "f.png", ("easy", 1.0), per_row=2, length=300.0)
    image = iio.imread(path)
    assert image.shape[:2] == (2 * 2.7 * 80, 2 * 2.2 * 80)  # 2 x 2 panels at 80 dpi
    assert path.stat().st_size < 200_000


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        record()
    else:
        sys.exit("usage: python tests/test_procedural.py --record")
