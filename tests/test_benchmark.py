"""mjdrive-score (mjdrive.benchmark): the fixed protocol, its determinism, every policy kind."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module

from mjdrive import benchmark
from mjdrive.car import ACTION_NAMES
from mjdrive.speed_bound import drive_bound_seconds

GOLDEN = Path(__file__).parent / "golden" / "score_scripted_oval.json"


@pytest.fixture(scope="module")
def scripted_oval():
    return benchmark.score("scripted", "oval", episodes=2, label="scripted")


def test_the_same_policy_gets_the_same_score(scripted_oval):
    again = benchmark.score("scripted", "oval", episodes=2, label="scripted")
    assert json.dumps(again, sort_keys=True) == json.dumps(scripted_oval, sort_keys=True)


def test_the_score_matches_the_recorded_one():
    # The protocol (seed offsets, jitter, streams) and the physics under it: a change to
    # either changes this score. Re-record only with a new protocol or env version:
    #   python -m mjdrive.benchmark --scripted --track oval --episodes 2 \
    #       --json tests/golden/score_scripted_oval.json
    want = json.loads(GOLDEN.read_text())
    got = benchmark.score("scripted", "oval", episodes=2)
    assert got["score"] == pytest.approx(want["score"], rel=1e-6)
    assert got["scoring_protocol"] == want["scoring_protocol"] and got["env_ids"] == want["env_ids"]
    for g, w in zip(got["drives"], want["drives"], strict=True):
        assert g["steps"] == w["steps"] and g["completed"] == w["completed"]
        assert g["start_arc_length"] == pytest.approx(w["start_arc_length"], abs=1e-6)


def test_a_scripted_lap_scores_its_bound_over_its_time(scripted_oval):
    r = scripted_oval
    assert r["completion_rate"] == 1.0 and r["episodes"] == 2 and len(r["drives"]) == 4
    assert {d["stream"] for d in r["drives"]} == {"jittered_fixed", "unseen_starts"}
    for d in r["drives"]:
        assert d["bound_s"] == pytest.approx(drive_bound_seconds("oval", d["start_arc_length"]))
        assert d["score"] == pytest.approx(d["bound_s"] / d["sim_time"]) and 0 < d["score"] < 1
    assert r["score"] == pytest.approx(np.mean([d["score"] for d in r["drives"]]))
    # unseen starts start along the track; the jittered fixed ones at the fixed start
    assert all(d["start_arc_length"] == 0 for d in r["drives"][:2])
    assert all(d["start_arc_length"] > 1 for d in r["drives"][2:])
    assert r["lap_min_median"] * 60 > drive_bound_seconds("oval") and r["versions"]["env"] >= 1
    assert r["env_ids"]["jittered_fixed"].startswith("mjdrive/TrackFixedStart-v")
    assert benchmark.markdown_row(r).startswith("| scripted | oval | v")


def test_a_policy_that_never_arrives_scores_zero():
    brake = ACTION_NAMES.index("brake")
    r = benchmark.score(lambda obs: brake, "oval", episodes=1)
    assert r["score"] == 0 and r["completion_rate"] == 0
    assert math.isnan(r["lap_min_median"]) and r["lap_min_iqr"] is None
    assert r["failed_distance_median"] < 5.0
    assert "| - |" in benchmark.markdown_row({**r, "label": "brake"})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"episodes": 0}, "episodes must be an int >= 1"),
        ({"episodes": 2.5}, "episodes must be an int >= 1"),
        ({"seed": -1}, "seed must be an int >= 0"),
        ({"version": 99}, "env version 99 is not registered"),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        benchmark.score("scripted", "oval", **kwargs)


def test_a_policy_that_is_not_callable_is_refused():
    with pytest.raises(ValueError, match="policy must be callable"):
        benchmark.score("pretrained:paper-dynamic", "oval")


def test_the_command_scores_a_callable_and_writes_json(tmp_path, monkeypatch, capsys):
    (tmp_path / "my_agent.py").write_text("def drive(obs):\n    return 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "s.json"
    argv = ["--callable", "my_agent:drive", "--track", "oval", "--episodes", "1"]
    assert benchmark.main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["label"] == "my_agent:drive" and len(data["drives"]) == 2
    assert "score" in capsys.readouterr().out
    assert benchmark.main(["--callable", "my_agent", "--track", "oval"]) == 2
    assert "package.module:function" in capsys.readouterr().err
    assert benchmark.main(["--pretrained", "nope", "--track", "oval"]) == 2
    assert "no pretrained policy named 'nope'" in capsys.readouterr().err
    assert benchmark.main([str(tmp_path / "none.onnx"), "--track", "oval"]) == 2


@pytest.mark.slow  # torch + an ONNX export: ~5 s
def test_an_onnx_file_scores_through_the_command(tmp_path):
    require_module("onnxruntime", "export")
    from mjdrive.train.agent.q_network import QNetwork
    from mjdrive.train.policies.onnx_export import export_onnx

    path = export_onnx(QNetwork(10, 7), tmp_path / "p.onnx")
    out = tmp_path / "s.json"
    assert (
        benchmark.main([str(path), "--track", "oval", "--episodes", "1", "--json", str(out)]) == 0
    )
    assert json.loads(out.read_text())["env_ids"]["jittered_fixed"].startswith("mjdrive/TrackFixed")


@pytest.mark.slow  # SB3 + torch
@pytest.mark.parametrize("algo, env_id", [("DQN", "TrackFixedStart"), ("PPO", "TrackContinuous")])
def test_an_sb3_model_scores_through_the_command(tmp_path, algo, env_id):
    sb3 = require_module("stable_baselines3", "bench")
    import gymnasium

    env = gymnasium.make(f"mjdrive/{env_id}-v1", track="oval")
    model = getattr(sb3, algo)("MlpPolicy", env, device="cpu", seed=0)
    model.save(tmp_path / "m.zip")
    env.close()
    out = tmp_path / "s.json"
    argv = [str(tmp_path / "m.zip"), "--track", "oval", "--episodes", "1", "--json", str(out)]
    assert benchmark.main(argv) == 0
    ids = json.loads(out.read_text())["env_ids"]
    # a continuous model is scored on the continuous ids without being told
    assert ("Continuous" in ids["jittered_fixed"]) == (algo == "PPO")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    assert benchmark.main([str(junk), "--track", "oval"]) == 2
