"""Prioritised starts in the env (``TrackVectorEnv.set_start_focus``, mjdrive.start_focus):
the draws go where told, share 0 draws what an env without a focus draws, bad values are
clear errors."""

from __future__ import annotations

from contextlib import closing

import numpy as np
import pytest

from mjdrive.centerline import load_track
from mjdrive.vector import TrackVectorEnv

OVAL = load_track("oval").length
KW = {"lateral_jitter": 0.3, "yaw_jitter": 0.1}
#: Oval-sized lead and spread (the defaults, 150 + 100 m, are longer than the 174 m oval).
LEAD, SPREAD = 30.0, 20.0


def _env(seed: int = 7, task: str = "dynamic_start", n: int = 8, **task_kwargs):
    kw = {**KW, "random": seed, **task_kwargs}
    return closing(TrackVectorEnv(n, task, "oval", task_kwargs=kw, num_threads=1))


def _starts(env, resets: int) -> np.ndarray:
    """``(resets, N, 4)``: each reset's start arc length, x, y, yaw of every car."""
    out = []
    for _ in range(resets):
        _, info = env.reset()
        out.append(np.stack([info[k] for k in ("start_arc_length", "x", "y", "yaw")], axis=1))
    return np.array(out)


def _before(s: np.ndarray, arc: float) -> np.ndarray:
    """Whether each start lies in [arc - LEAD - SPREAD, arc - LEAD] around the loop."""
    return (arc - LEAD - s) % OVAL <= SPREAD + 1e-9


@pytest.mark.parametrize("fixed_fraction", [0.0, 0.5])
def test_share_one_puts_every_start_just_before_an_arc(fixed_fraction):
    arcs = [40.0, 10.0]  # the second one's window wraps past the loop's start
    with _env(fixed_start_fraction=fixed_fraction) as env:
        env.set_start_focus(arcs, 1.0, LEAD, SPREAD)
        s = _starts(env, 25)[..., 0].ravel()
    near = np.stack([_before(s, a) for a in arcs])
    assert near.any(axis=0).all(), s[~near.any(axis=0)]
    # both arcs drawn, about half each, and the starts spread over the whole stretch
    assert 0.35 < near[0].mean() < 0.65
    offsets = (arcs[0] - LEAD - s[near[0]]) % OVAL
    assert offsets.min() < 0.2 * SPREAD and offsets.max() > 0.8 * SPREAD
    assert np.all((0.0 <= s) & (s < OVAL))


def test_uniform_starts_fall_there_rarely_so_the_test_can_fail():
    with _env() as env:
        s = _starts(env, 25)[..., 0].ravel()
    assert _before(s, 40.0).mean() < 0.25


def test_a_share_moves_about_that_share_of_the_draws():
    with _env() as env:
        env.set_start_focus([100.0], 0.3, LEAD, SPREAD)
        s = _starts(env, 40)[..., 0].ravel()
    # the focused stretch is 20 m of 174: the uniform draws add about 0.7 * 20 / 174
    assert 0.2 < _before(s, 100.0).mean() < 0.5


@pytest.mark.parametrize("focus", [([50.0], 0.0), ([], 0.7), (np.array([]), 1.0)])
def test_share_zero_or_no_arcs_draws_exactly_what_no_focus_draws(focus):
    arcs, share = focus
    with _env() as plain, _env() as focused:
        want = _starts(plain, 6)
        focused.set_start_focus([50.0], 1.0, LEAD, SPREAD)  # on, then off again
        focused.set_start_focus(arcs, share, LEAD, SPREAD)
        np.testing.assert_array_equal(_starts(focused, 6), want)


def test_a_seed_repeats_the_focused_draws_and_the_focus_changes_them():
    runs = []
    for _ in range(2):
        with _env(seed=3) as env:
            env.set_start_focus([60.0, 150.0], 0.5, LEAD, SPREAD)
            runs.append(_starts(env, 5))
    np.testing.assert_array_equal(runs[0], runs[1])
    with _env(seed=3) as env:
        assert not np.array_equal(_starts(env, 5), runs[0])


def test_the_focus_is_not_part_of_the_rng_state_and_a_resume_sets_it_again():
    with _env() as a, _env(seed=99) as b:
        a.set_start_focus([60.0], 0.5, LEAD, SPREAD)
        a.reset()
        state = a.get_rng_state()
        want = _starts(a, 4)
        b.set_rng_state(state)
        assert not np.array_equal(_starts(b, 4), want)  # no focus: other starts
        b.set_rng_state(state)
        b.set_start_focus([60.0], 0.5, LEAD, SPREAD)
        np.testing.assert_array_equal(_starts(b, 4), want)


@pytest.mark.parametrize(
    "args, match",
    [
        (([1.0], 1.5, LEAD, SPREAD), r"share=1.5 is a probability; use a value in \[0, 1\]"),
        (([1.0], -0.1, LEAD, SPREAD), "share .* must be a number >= 0"),
        (([1.0], True, LEAD, SPREAD), "share .* must be a number >= 0, got True"),
        (([1.0], 0.5, -1.0, SPREAD), r"lead \(m\) must be a number >= 0"),
        (([1.0], 0.5, LEAD, float("nan")), r"spread \(m\) must be a number >= 0"),
        (([1.0], 0.5, 150.0, 100.0), "lead \\+ spread = 250 m must be shorter than the track"),
        ((["x"], 0.5, LEAD, SPREAD), "arcs must be a sequence of arc lengths"),
        (([1.0, float("inf")], 0.5, LEAD, SPREAD), "arcs must be finite"),
    ],
)
def test_bad_values_are_clear_errors(args, match):
    with _env(n=1) as env:
        with pytest.raises(ValueError, match=match):
            env.set_start_focus(*args)
        assert env.task.start_focus is None  # nothing was set


def test_the_fixed_start_refuses_a_focus():
    with _env(task="fixed_start", n=1) as env:
        with pytest.raises(ValueError, match="the fixed_start task draws none.*--start dynamic"):
            env.set_start_focus([10.0], 0.5, LEAD, SPREAD)
