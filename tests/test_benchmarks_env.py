"""Smoke test of benchmarks/env_speed.py: every variant runs a few steps and reports a rate."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from benchmarks import env_speed
from benchmarks.minimal_env import MinimalTrackEnv

#: The pieces of one dm_control step that profile_dm_step times, in its order.
STEP_PIECES = [
    "before_step (action -> ctrl)",
    "physics.step (substeps + sensors)",
    "task.after_step (progress, reward terms, diagnostics)",
    "get_reward",
    "get_observation (state)",
    "get_termination + TimeStep",
]


def _cars(name: str) -> int:
    return {"sync2": 2, "async2": 2}.get(
        name, env_speed.VECTOR_ENVS if name.startswith("vector") else 1
    )


def test_env_speed_functions_return_positive_numbers():
    results = env_speed.measure("oval", steps=12, repeats=1, seed=0)
    assert set(results) == set(env_speed.VARIANTS)
    for name, res in results.items():
        assert np.isfinite(res["steps_per_s"]) and res["steps_per_s"] > 0, name
        assert np.isfinite(res["cpu_steps_per_s"]) and res["cpu_steps_per_s"] > 0, name
        # no car crashes in 12 steps from the start: one episode per car, the first
        assert res["episodes"] == _cars(name) and len(res["all"]) == 1, name
        assert len(res["cpu_all"]) == 1 and res["median_steps_per_s"] == res["all"][0], name
    lines = env_speed.ratio_lines(results)
    assert any("hand-written" in line and "target" in line for line in lines)

    prof = env_speed.profile_dm_step("oval", steps=10)
    assert prof.pop("episodes") == 0  # 10 steps from the start end no episode: no reset
    assert list(prof) == [*STEP_PIECES, "reset (per episode)"]
    assert prof.pop("reset (per episode)") == (0.0, 0.0)
    for piece, (mean, med) in prof.items():  # every piece of every step was timed
        assert np.isfinite(mean) and mean > 0 and np.isfinite(med) and med > 0, piece
    costs = env_speed.micro_costs("oval", number=5)
    assert all(np.isfinite(v) and v > 0 for v in costs.values())


def test_minimal_env_reads_the_same_on_the_pooled_and_the_full_model():
    """The yardstick steps the wall pool as the envs do; its readings are every wall's."""
    pooled, full = MinimalTrackEnv("oval"), MinimalTrackEnv("oval", pooled=False)
    assert pooled.pool is not None and full.pool is None
    assert pooled.model.ngeom < full.model.ngeom
    a, _ = pooled.reset(seed=0)
    b, _ = full.reset(seed=0)
    assert a.tobytes() == b.tobytes()
    rng = np.random.default_rng(0)
    for action in rng.choice(7, size=80, p=[0.6, 0.1, 0.1, 0.1, 0.0, 0.0, 0.1]):
        a, ra, ta, _, _ = pooled.step(action)
        b, rb, tb, _, _ = full.step(action)
        assert a.tobytes() == b.tobytes() and ra == rb and ta == tb
        if ta:
            break


def test_minimal_env_matches_spaces():
    env = MinimalTrackEnv("oval")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, reward, terminated, truncated, _ = env.step(0)
    assert obs.shape == (10,) and np.isfinite(reward)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)


def test_env_speed_json_has_every_figure_and_the_issue_17_keys(tmp_path):
    path = tmp_path / "speed.json"
    argv = ["--track", "oval", "--steps", "16", "--repeats", "1", "--vector-envs", "4"]
    assert env_speed.main([*argv, "--skip", "async2", "shimmy", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    for key in ("gym_over_handwritten", "gym_over_raw", "vector_t1_over_single",
                "vector_t2_over_single"):  # fmt: skip
        assert np.isfinite(report[key]) and report[key] > 0, key
    assert report["ratios"]["vector_t2_over_single"]["target"] == 1.5
    assert report["ratios"]["vector_t2_over_single"]["clock"] == "wall"
    for key, r in report["ratios"].items():  # one repetition: one pair, its own spread
        assert r["pairs"] == report[f"{key}_pairs"] and len(r["pairs"]) == 1, key
        assert r["value"] == r["pairs"][0] == r["spread"]["min"] == r["spread"]["max"], key
        assert r["best_of"] == pytest.approx(r["value"]) and r["spread"]["n"] == 1, key
    assert len(report["load_average_start"]) == len(report["load_average_end"]) == 3
    assert {"vector_t1", "vector_t2", "gym", "raw", "minimal"} <= set(report["variants"])
    assert report["machine"]["cpus"] == os.cpu_count() and report["settings"]["vector_envs"] == 4
    for name, res in report["variants"].items():
        cars = 4 if name.startswith("vector") else _cars(name)
        assert res["episodes"] == cars and res["steps_per_s"] > 0, name
    assert report["micro_costs_us"] and all(v > 0 for v in report["micro_costs_us"].values())
    profile = report["profile_dm_step_us"]
    assert profile["episodes"] == 0  # 16 steps from the start end no episode
    assert list(profile) == ["episodes", *STEP_PIECES, "reset (per episode)"]
    assert all(profile[k]["mean"] > 0 and profile[k]["median"] > 0 for k in STEP_PIECES)


def test_env_speed_times_procedural_tracks_of_the_shipped_length():
    results = env_speed.measure(
        "technical", steps=12, repeats=1, seed=0, variants=["gym", "procgen"], procgen_tracks=2
    )
    assert results["procgen"]["cpu_steps_per_s"] > 0 and results["procgen"]["episodes"] == 1
    ratio = env_speed.ratios(results, "technical")["procgen_over_gym"]
    assert ratio["target"] == 0.8 and np.isfinite(ratio["value"])
