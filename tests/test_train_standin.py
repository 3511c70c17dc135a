"""The kinematic stand-in of the mjdrive track (tests/helpers.py) passes the env checks.

Other test modules import ``StandInTrack`` / ``make_standin`` from ``helpers``; the names are
re-exported here for older imports.
"""

import numpy as np
from helpers import StandInTrack, make_standin  # noqa: F401  (re-exported)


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
