"""mjdrive-export: ONNX / TorchScript exports decide like torch on recorded env states; int8
agreement; building a shipped policy; clear errors for bad paths."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig
from mjdrive.train.policies.export_parity import compare, record_states
from mjdrive.train.policies.onnx_export import (
    export_onnx,
    export_torchscript,
    load_q_network,
    main,
    quantize_int8,
)
from mjdrive.train.policies.ship import ship
from mjdrive.train.policies.torch_policy import evaluate_policy
from mjdrive.train.runs.checkpoint import CheckpointError

from mjdrive.onnx_policy import OnnxPolicy
from mjdrive.pretrained import load_files

# torch marks TorchScript and its TorchScript-based ONNX exporter deprecated (docs/EXPORT.md)
pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:torch"),
    pytest.mark.filterwarnings("ignore:You are using the legacy TorchScript-based ONNX export"),
]

N_STATES = 1500  # the CLI records 10 000; enough here to cover crashes, turns and straights
SHORT = {"time_limit": 20.0}  # s of sim time: keeps the greedy drives of the tests short


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A small checkpoint written by the trainer's own save path (stand-in env, 32x32 MLP)."""
    runs = tmp_path_factory.mktemp("runs")
    cfg = TrainConfig(
        name="tiny",
        runs_dir=str(runs),
        num_envs=2,
        hidden=(32, 32),
        buffer_size=2000,
        learning_starts=50,
        batch_size=16,
        exploration_episodes=2,
        eps_k_max=10,
        train_freq=2,
        target_update_interval=20,
        eval_every=4,
        checkpoint_every=4,
        max_episodes=8,
        progress=False,
        tensorboard=False,
        seed=0,
        environment_kwargs=SHORT,
    )
    dqn.train(cfg, env_fn=make_standin)
    run = runs / "tiny"
    assert (run / "best.pt").is_file() and (run / "checkpoint.pt").is_file()
    return run


@pytest.fixture(scope="module")
def states(trained):
    q_net, _ = load_q_network(trained / "best.pt")

    def greedy(obs):
        with torch.inference_mode():
            return int(q_net(torch.as_tensor(obs, dtype=torch.float32)[None]).argmax())

    return record_states(greedy, N_STATES, "paper", "dynamic", epsilon=0.2, seed=1)


def _torch_q(q_net, x):
    with torch.inference_mode():
        return q_net(torch.from_numpy(np.asarray(x, np.float32))).numpy()


def test_recorded_states_are_real_env_states(states):
    assert states.shape == (N_STATES, 10) and states.dtype == np.float32
    ranges, v, psi = states[:, :8], states[:, 8], states[:, 9]
    assert ranges.min() >= 0.0 and ranges.max() <= 1.0  # normalised rangefinder readings
    assert np.all(np.abs(psi) <= np.pi + 1e-6)
    assert v.max() > 0.05  # the car moved
    assert len(np.unique(states.round(4), axis=0)) > 0.9 * N_STATES  # not a few repeats


def test_onnx_fp32_same_greedy_action_and_q_within_tolerance(trained, states, tmp_path):
    q_net, _ = load_q_network(trained / "best.pt")
    path = export_onnx(q_net, tmp_path / "p.onnx")
    res = compare(_torch_q(q_net, states), OnnxPolicy(path).q_batch, states)
    assert res["n"] == N_STATES
    assert res["q_within_tolerance"], res
    assert res["disagreements"] == res["near_ties"], res  # only exact ties may flip
    assert res["max_abs_q_diff"] < 1e-4


def test_onnx_policy_batch_and_single_agree(trained, states, tmp_path):
    q_net, _ = load_q_network(trained)  # a run folder works too
    pol = OnnxPolicy(export_onnx(q_net, tmp_path / "p.onnx"))
    acts = pol.act_batch(states[:50])
    assert [pol(s) for s in states[:50]] == acts.tolist()
    assert pol.q_values(states[0]).shape == (7,)


def test_torchscript_loads_and_matches(trained, states, tmp_path):
    q_net, _ = load_q_network(trained / "best.pt")
    path = export_torchscript(q_net, tmp_path / "p.pt")
    ts = torch.jit.load(str(path))
    with torch.inference_mode():
        q_ts = ts(torch.from_numpy(states)).numpy()
    np.testing.assert_allclose(q_ts, _torch_q(q_net, states), rtol=0, atol=1e-5)
    assert np.array_equal(q_ts.argmax(1), _torch_q(q_net, states).argmax(1))


def test_int8_agreement_is_a_fraction(trained, states, tmp_path):
    q_net, _ = load_q_network(trained / "best.pt")
    fp32 = export_onnx(q_net, tmp_path / "p.onnx")
    int8 = quantize_int8(fp32, tmp_path / "p8.onnx")
    assert int8.stat().st_size < fp32.stat().st_size  # the weights really are 8-bit
    q32 = OnnxPolicy(fp32).q_batch(states)
    res = compare(q32, OnnxPolicy(int8).q_batch, states)
    assert 0.0 <= res["action_agreement"] <= 1.0
    assert res["disagreements"] == round((1 - res["action_agreement"]) * N_STATES)
    assert res["action_agreement"] > 0.5  # quantisation error, not a broken graph
    assert 0.0 < res["max_abs_q_diff"] < res["q_scale"]


def test_cli_check_writes_a_passing_report(trained, tmp_path, capsys):
    out = tmp_path / "report.json"
    rc = main(
        [
            str(trained / "best.pt"),
            "--onnx",
            str(tmp_path / "p.onnx"),
            "--torchscript",
            str(tmp_path / "p.pt"),
            "--check",
            "--states",
            "300",
            "--json",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "parity: passed" in text and "ONNX int8 vs ONNX fp32" in text
    report = json.loads(out.read_text())
    assert report["states"]["n"] == 300 and report["passed"]
    for key in ("onnx_fp32", "torchscript", "int8_vs_fp32"):
        assert 0.0 <= report[key]["action_agreement"] <= 1.0
    for key in ("drive_fp32", "drive_int8"):  # the greedy result on the track
        assert report[key]["distance"] >= 0.0 and isinstance(report[key]["completed"], bool)


def test_missing_and_corrupt_checkpoints_give_clear_errors(tmp_path, capsys):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_q_network(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_q_network(bad)
    assert main([str(bad), "--onnx", str(tmp_path / "x.onnx")]) == 2
    err = capsys.readouterr().err
    assert "mjdrive-export: error:" in err and "bad.pt" in err
    assert not (tmp_path / "x.onnx").exists()
    with pytest.raises(ValueError, match="no pretrained policy named 'nope'"):
        load_q_network("pretrained:nope")


def test_bad_outputs_and_arguments(trained, tmp_path):
    q_net, _ = load_q_network(trained / "best.pt")
    with pytest.raises(ValueError, match="is a folder"):
        export_onnx(q_net, tmp_path)
    with pytest.raises(ValueError, match="does not exist"):
        OnnxPolicy(tmp_path / "none.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00junk")
    with pytest.raises(ValueError, match="cannot be loaded"):
        OnnxPolicy(junk)
    with pytest.raises(SystemExit):  # nothing to do
        main([str(trained / "best.pt")])
    with pytest.raises(SystemExit):  # both a checkpoint and a pretrained name
        main([str(trained / "best.pt"), "--pretrained", "paper-dynamic", "--onnx", "x.onnx"])


def test_ship_writes_a_loadable_policy_whose_card_is_measured(trained, tmp_path):
    card = ship(trained / "best.pt", "tiny-test", tmp_path, description="test")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny-test.json", "tiny-test.npz"]
    policy = load_files(tmp_path, "tiny-test")
    assert policy.card == card and policy.hidden == (32, 32)
    assert card["eval_env_id"] == "mjdrive/TrackFixedStart-v1"
    assert card["training"]["config"]["environment_kwargs"] == SHORT
    q_net, _ = load_q_network(trained / "best.pt")
    probe = np.random.default_rng(0).uniform(0, 1, (200, 10))
    np.testing.assert_allclose(policy.q_batch(probe), _torch_q(q_net, probe), atol=1e-4)
    # the card's figures are what driving the shipped files gives
    r = evaluate_policy(policy, "paper", "fixed", environment_kwargs=SHORT, trajectory=False)[0]
    got = card["greedy_result"]
    assert got["distance"] == pytest.approx(r["distance"]) and got["steps"] == r["steps"]
    assert got["completed"] == r["completed"]
    with pytest.raises(ValueError, match="letters, digits"):
        ship(trained / "best.pt", "../evil", tmp_path)


def test_export_a_shipped_policy(tmp_path, capsys):
    from mjdrive import pretrained

    path = tmp_path / "paper.onnx"
    assert main(["--pretrained", "paper-dynamic", "--onnx", str(path)]) == 0
    assert "paper.onnx" in capsys.readouterr().out
    policy = pretrained.load("paper-dynamic")
    probe = np.random.default_rng(1).uniform(0, 1, (100, 10)).astype(np.float32)
    np.testing.assert_allclose(
        OnnxPolicy(path).q_batch(probe), policy.q_batch(probe), rtol=1e-5, atol=1e-4
    )
