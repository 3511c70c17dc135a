"""Smoke test of benchmarks/train_speed.py: every piece runs on tiny sizes and the JSON holds
the figures the issue asks for (no timing is asserted)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import require_module

from benchmarks import train_speed


def test_pieces_are_positive():
    env = train_speed.env_cost("oval", num_envs=2, steps=20)
    assert env["cpu_s"] > 0 and env["wall_s"] > 0
    hp = dict(
        hidden=(16,),
        lr=1e-3,
        gamma=0.99,
        batch=8,
        buffer=500,
        starts=10,
        train_freq=4,
        gradient_steps=1,
        target_updates=10,
        eps=0.1,
        num_envs=2,
        threads=1,
    )
    upd = train_speed.learner_cost(hp, n=5)
    assert upd["cpu_s"] > 0 and upd["wall_s"] > 0


@pytest.mark.slow
def test_main_writes_the_json_figures(tmp_path):
    require_module("stable_baselines3", "bench")
    out = tmp_path / "t.json"
    assert (
        train_speed.main(
            [
                "--steps",
                "400",
                "--updates",
                "5",
                "--modes",
                "sync",
                "async-thread",
                "--repeat",
                "2",
                "--side-by-side",
                "0.5",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    d = json.loads(out.read_text())
    for key in (
        "ours_steps_per_s",
        "sb3_steps_per_s",
        "ours_over_sb3",
        "limit_steps_per_s",
        "ours_over_limit",
        "ours_sync_steps_per_s",
        "ours_async_thread_steps_per_s",
        "env_cpu_us_per_step",
        "learner_cpu_us_per_env_step",
    ):
        assert np.isfinite(d[key]) and d[key] > 0, key
    assert d["ours_steps_per_s"] == max(
        d["ours_sync_steps_per_s"], d["ours_async_thread_steps_per_s"]
    )
    assert d["ours_over_limit"] == pytest.approx(d["ours_steps_per_s"] / d["limit_steps_per_s"])
    # the reported repetition is one of the two, the one with the lower ratio (median of 2)
    reps = d["repetitions"]
    assert len(reps) == 2 and d["ours_over_limit"] == min(r["ours_over_limit"] for r in reps)
    # every ratio also as the median of its pairs, one per repetition (SB3 runs in each)
    assert all("sb3_steps_per_s" in r for r in reps)
    paired = d["paired"]
    for key in ("ours_over_limit", "ours_sync_over_limit", "ours_async_thread_over_limit",
                "side_by_side_over_limit", "sb3_over_limit", "ours_over_sb3"):  # fmt: skip
        assert paired[key]["n"] == 2 and d[f"{key}_pairs"] == paired[key]["values"], key
    assert d["ours_over_limit_pairs"] == pytest.approx([r["ours_over_limit"] for r in reps])
    assert d["ours_over_sb3_pairs"] == pytest.approx([r["ours_over_sb3"] for r in reps])
    assert paired["ours_over_limit"]["median"] == pytest.approx(np.mean(d["ours_over_limit_pairs"]))
    assert d["machine_facts"]["cores"] > 0 and len(d["load_average_end"]) == 3
    sbs = d["side_by_side"]
    assert sbs["env_cpu_us_per_step"] > 0 and sbs["learner_cpu_ms_per_update"] > 0
    assert sbs["limit_steps_per_s"] == pytest.approx(
        2 / (sbs["env_cpu_us_per_step"] + sbs["learner_cpu_ms_per_update"] * 1e3 / 4) * 1e6
    )
