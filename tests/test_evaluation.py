"""The core evaluation module: the Policy protocols every policy class implements, the one
numpy MLP forward, checkpoint loading without importing the trainer, any Gymnasium env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from mjdrive import pretrained
from mjdrive.analysis.trace import TracingPolicy
from mjdrive.evaluation import (
    Policy,
    QPolicy,
    ScriptedPolicy,
    evaluate_batch,
    evaluate_policy,
    load_policy,
    make_env,
    mlp_q_values,
    summarize,
)


def _q_network(obs_dim=10, n_actions=7, hidden=(16, 8), seed=0):
    torch = pytest.importorskip("torch")
    from mjdrive.train.agent.q_network import QNetwork

    torch.manual_seed(seed)
    return QNetwork(obs_dim, n_actions, hidden)


def test_every_policy_class_implements_the_protocol(tmp_path):
    from mjdrive.train.policies.torch_policy import GreedyPolicy

    greedy = GreedyPolicy(_q_network())
    shipped = pretrained.load("paper-dynamic")
    env = make_env("oval", "fixed", seed=0)
    try:
        scripted = ScriptedPolicy(env, "oval")
        tracing = TracingPolicy(shipped)
        for policy in (greedy, shipped, scripted, tracing):
            assert isinstance(policy, Policy), type(policy).__name__
        for policy in (greedy, shipped):
            assert isinstance(policy, QPolicy), type(policy).__name__
        obs, _ = env.reset()
        for policy in (greedy, shipped, scripted, tracing):
            assert 0 <= policy(obs) < 7
    finally:
        env.close()
    assert not isinstance(object(), Policy)
    assert isinstance(lambda obs: 0, Policy)  # a function is a policy too


def test_the_onnx_policy_implements_the_q_policy(tmp_path):
    pytest.importorskip("onnxruntime")
    from mjdrive.train.policies.onnx_export import export_onnx

    from mjdrive.onnx_policy import OnnxPolicy

    q_net = _q_network()
    policy = OnnxPolicy(export_onnx(q_net, tmp_path / "p.onnx"))
    assert isinstance(policy, QPolicy)
    obs = np.random.default_rng(0).normal(size=(5, 10)).astype(np.float32)
    np.testing.assert_array_equal(policy.act_batch(obs), q_net.greedy_numpy(obs))


def _reference_forward(layers, x):
    """The forward pass PretrainedPolicy.q_batch had before it used mlp_q_values."""
    for i, (w, b) in enumerate(layers):
        x = x @ w.T + b
        if i < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return x


def test_one_numpy_forward_for_the_shipped_policy_and_the_trainer():
    torch = pytest.importorskip("torch")
    obs = np.random.default_rng(1).normal(size=(64, 10))
    shipped = pretrained.load("paper-dynamic")
    np.testing.assert_array_equal(shipped.q_batch(obs), _reference_forward(shipped.layers, obs))
    np.testing.assert_array_equal(mlp_q_values(shipped.layers, obs), shipped.q_batch(obs))
    q_net = _q_network()
    x = obs.astype(np.float32)
    with torch.inference_mode():
        q_torch = q_net(torch.from_numpy(x)).numpy()
    linears = [m for m in q_net.net if isinstance(m, torch.nn.Linear)]
    layers = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in linears]
    q_np = mlp_q_values(layers, x)
    assert q_np.dtype == np.float32
    np.testing.assert_allclose(q_np, q_torch, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(q_net.greedy_numpy(x), q_np.argmax(axis=1))


def test_load_policy_reads_pretrained_in_numpy_and_checkpoints_through_the_entry_point(
    tmp_path,
):
    assert isinstance(load_policy("pretrained:paper-dynamic"), pretrained.PretrainedPolicy)
    with pytest.raises(ValueError, match="shipped"):
        load_policy("pretrained:nope")
    torch = pytest.importorskip("torch")
    from mjdrive.train.policies.torch_policy import GreedyPolicy
    from mjdrive.train.runs.checkpoint import save_checkpoint

    q_net = _q_network()
    save_checkpoint(
        tmp_path / "best.pt",
        {"obs_dim": 10, "n_actions": 7, "hidden": [16, 8], "q_net": q_net.state_dict()},
    )
    policy = load_policy(tmp_path)
    assert isinstance(policy, GreedyPolicy) and isinstance(policy, QPolicy)
    obs = np.zeros((1, 10), np.float32)
    with torch.inference_mode():
        assert policy(obs) == int(q_net(torch.from_numpy(obs)).argmax())


def test_evaluation_on_another_gymnasium_env_reports_return_and_length():
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    results = evaluate_policy(lambda obs: int(obs[2] > 0), episodes=2, env=env)
    env.close()
    assert [set(r) for r in results] == [{"return", "steps"}] * 2
    assert all(r["return"] == r["steps"] > 0 for r in results)
    s = summarize(results)
    assert set(s) == {"return", "length"}
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make("CartPole-v1")] * 3,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    drives = evaluate_batch(lambda o: (o[:, 2] > 0).astype(np.int64), envs, seed=5)
    envs.close()
    assert len(drives) == 3 and all(set(d) == {"return", "steps"} for d in drives)


def test_mjdrive_evaluation_still_reports_the_paper_metrics():
    shipped = pretrained.load("paper-dynamic")
    (r,) = evaluate_policy(
        shipped, "oval", "fixed", 1, environment_kwargs={"time_limit": 5.0}, seed=0
    )
    assert {"distance", "completed", "completion_time_min", "x", "y", "arc_length"} <= set(r)
    assert len(r["x"]) == r["steps"] + 1
