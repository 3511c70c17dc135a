"""The stand-in env (tests/helpers.py) itself: it passes check_env and is hard at random."""

import numpy as np
from helpers import StandInTrack


def test_standin_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(StandInTrack(), skip_render_check=True)


def test_standin_random_policy_is_short():
    env = StandInTrack(seed=1)
    rng = np.random.default_rng(0)
    dists = []
    for _ in range(50):
        env.reset()
        done = False
        while not done:
            _, _, term, trunc, info = env.step(int(rng.integers(7)))
            done = term or trunc
        dists.append(info["distance"])
    assert np.mean(dists) < 15.0
