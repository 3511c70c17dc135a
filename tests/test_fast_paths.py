"""The speed switches of train/agent/fast_paths.py: the reference update is the stock one (an
SB3-style update written out here), each bit-identical switch changes no bit of it, the
fused Adam only the last ones, a resume keeps the optimiser its switch asks for, and a
switch that cannot run here says why."""

import copy

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from mjdrive.train.agent import fast_paths
from mjdrive.train.agent.learner import Learner
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.config import TrainConfig

BIT_IDENTICAL = ("fast_clip", "layer_cache")


def _cfg(**kw):
    base = dict(hidden=(32, 16), batch_size=16, buffer_size=100, lr=1e-2, gamma=0.9,
                target_update_interval=3, n_step=2, lr_decay_steps=0,
                max_grad_norm=0.5)  # fmt: skip
    return TrainConfig(**{**base, **kw})


def _reference(**kw):
    return _cfg(**{**fast_paths.REFERENCE, **kw})


def _batches(n=12, seed=0, obs_dim=4, n_actions=3, size=16):
    rng = np.random.default_rng(seed)
    return [
        {
            "obs": rng.standard_normal((size, obs_dim), dtype=np.float32),
            "actions": rng.integers(0, n_actions, size).astype(np.int64),
            "rewards": (10 * rng.standard_normal(size)).astype(np.float32),
            "next_obs": rng.standard_normal((size, obs_dim), dtype=np.float32),
            "dones": (rng.random(size) < 0.2).astype(np.float32),
        }
        for _ in range(n)
    ]


def _train(cfg, batches, seed=0):
    torch.manual_seed(seed)
    learner = Learner(cfg, 4, 3)
    losses = [learner.update(b)["loss"].item() for b in batches]
    return learner, losses


def _params(learner):
    return [p.detach().clone() for p in learner.q_net.parameters()] + [
        p.detach().clone() for p in learner.q_net_target.parameters()
    ]


# --- the reference update is the stock one -------------------------------------------------
@pytest.mark.parametrize(("double", "loss", "tau"), [(True, "mse", 1.0), (False, "huber", 0.3)])
def test_reference_update_is_the_stock_sb3_style_update(double, loss, tau):
    cfg = _reference(double_dqn=double, loss=loss, tau=tau)
    batches = _batches()
    learner, losses = _train(cfg, batches)
    assert type(learner.q_net) is QNetwork and not learner.optimizer.param_groups[0]["fused"]

    # the same update written out with stock calls only (SB3's DQN.train, CleanRL's dqn.py)
    torch.manual_seed(0)
    q_net, q_net_target = QNetwork(4, 3, cfg.hidden), QNetwork(4, 3, cfg.hidden)
    q_net_target.load_state_dict(q_net.state_dict())
    optimizer = torch.optim.Adam(q_net.parameters(), lr=cfg.lr)
    expected = []
    for k, b in enumerate(batches, start=1):
        keys = ("obs", "actions", "rewards", "next_obs", "dones")
        obs, act, rew, nobs, done = (torch.from_numpy(b[key]) for key in keys)
        with torch.no_grad():
            next_q = q_net_target(nobs)
            if double:
                next_q = next_q.gather(1, q_net(nobs).argmax(dim=1, keepdim=True)).squeeze(1)
            else:
                next_q = next_q.max(dim=1).values
            y = rew + cfg.gamma**cfg.n_step * (1.0 - done) * next_q
        q = q_net(obs).gather(1, act.unsqueeze(1)).squeeze(1)
        td = F.smooth_l1_loss(q, y) if loss == "huber" else F.mse_loss(q, y)
        optimizer.zero_grad(set_to_none=True)
        td.backward()
        torch.nn.utils.clip_grad_norm_(q_net.parameters(), cfg.max_grad_norm)
        optimizer.step()
        if k % cfg.target_update_interval == 0:
            with torch.no_grad():  # SB3's polyak_update (a copy when tau = 1)
                target_params, params = list(q_net_target.parameters()), list(q_net.parameters())
                torch._foreach_mul_(target_params, 1.0 - tau)
                torch._foreach_add_(target_params, params, alpha=tau)
        expected.append(td.item())
    assert losses == expected
    want = [p.detach() for p in (*q_net.parameters(), *q_net_target.parameters())]
    assert all(torch.equal(got, ref) for got, ref in zip(_params(learner), want, strict=True))


# --- each switch against the reference -----------------------------------------------------
@pytest.mark.parametrize("switch", BIT_IDENTICAL)
@pytest.mark.parametrize("extra", [{}, {"double_dqn": False, "loss": "huber", "policy_ema": 0.1}])
def test_bit_identical_switches_change_no_bit_of_the_update(switch, extra):
    batches = _batches()
    ref, ref_losses = _train(_reference(**extra), batches)
    fast, fast_losses = _train(_reference(**extra, **{switch: True}), batches)
    assert fast_losses == ref_losses
    assert all(torch.equal(a, b) for a, b in zip(_params(fast), _params(ref), strict=True))
    if extra.get("policy_ema"):
        for a, b in zip(fast.policy_net.parameters(), ref.policy_net.parameters(), strict=True):
            assert torch.equal(a, b)


def test_the_switches_are_what_they_say():
    on = Learner(_cfg(), 4, 3)
    off = Learner(_reference(), 4, 3)
    assert isinstance(on.q_net, fast_paths.CachedQNetwork)
    assert isinstance(on.q_net_target, fast_paths.CachedQNetwork)
    assert type(off.q_net) is QNetwork
    assert on.optimizer.param_groups[0]["fused"] is True
    assert not off.optimizer.param_groups[0]["fused"]


def test_fused_adam_differs_only_in_the_last_bits():
    batches = _batches(n=30)
    ref, ref_losses = _train(_reference(), batches)
    fused, fused_losses = _train(_reference(fused_adam=True), batches)
    assert fused.optimizer.param_groups[0]["fused"] is True
    pairs = list(zip(_params(fused), _params(ref), strict=True))
    assert any(not torch.equal(a, b) for a, b in pairs), "the fused kernel should round its own way"
    for a, b in pairs:
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(fused_losses, ref_losses, rtol=1e-4)


@pytest.mark.parametrize("fused_then", [True, False])
def test_a_resume_with_the_switch_flipped_runs_the_adam_it_asks_for(fused_then):
    batches = _batches(n=6)
    saved, _ = _train(_cfg(fused_adam=fused_then), batches)
    state = saved.state_dict()
    resumed = Learner(_cfg(fused_adam=not fused_then), 4, 3)
    resumed.load_state_dict(copy.deepcopy(state))  # a state dict lends its moment tensors
    assert bool(resumed.optimizer.param_groups[0]["fused"]) is (not fused_then)
    # ... and it continues from the saved moments (one more step: the saved run's, to the last bits)
    twin = Learner(_cfg(fused_adam=fused_then), 4, 3)
    twin.load_state_dict(copy.deepcopy(state))
    resumed.update(batches[0])
    twin.update(batches[0])
    for a, b in zip(resumed.q_net.parameters(), twin.q_net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


# --- the layer cache -----------------------------------------------------------------------
@pytest.mark.parametrize("hidden", [(16,), (32, 16, 8)])
def test_cached_forward_is_the_sequential_arithmetic(hidden):
    # forward calls the layers' weights directly: the same numbers as the nn.Sequential,
    # bit for bit, and the same gradients
    torch.manual_seed(0)
    q = fast_paths.CachedQNetwork(4, 3, hidden)
    obs = torch.randn(64, 4)
    out = q(obs)
    assert torch.equal(out, q.net(obs))
    out.square().sum().backward()
    fast = [p.grad.clone() for p in q.parameters()]
    q.zero_grad()
    q.net(obs).square().sum().backward()
    assert all(torch.equal(a, p.grad) for a, p in zip(fast, q.parameters(), strict=True))
    assert set(q.state_dict()) == set(QNetwork(4, 3, hidden).state_dict())


def test_cached_forward_follows_weights_that_were_swapped():
    # the forward reads cached parameters: they must follow a deepcopy, .to() and a
    # load_state_dict that assigns new tensors, never the ones they replaced
    torch.manual_seed(0)
    q, other = fast_paths.CachedQNetwork(4, 3, (8,)), QNetwork(4, 3, (8,))
    obs = torch.randn(5, 4)
    twin = copy.deepcopy(q)
    with torch.no_grad():
        twin.net[0].weight.add_(1.0)
    assert torch.equal(twin(obs), twin.net(obs)) and not torch.equal(twin(obs), q(obs))
    q.to(torch.float64)
    assert torch.equal(q(obs.double()), q.net(obs.double()))
    q.load_state_dict({k: v.double() for k, v in other.state_dict().items()}, assign=True)
    assert q.net[0].weight is not twin.net[0].weight
    assert torch.equal(q(obs.double()), q.net(obs.double()))
    assert torch.allclose(q(obs.double()), other(obs).double(), atol=1e-6)


# --- the clip ------------------------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])  # below, around and above max_norm
def test_clip_grad_norm_is_torchs_bit_for_bit(scale):
    torch.manual_seed(1)
    a, b = QNetwork(4, 3, (32, 16)), QNetwork(4, 3, (32, 16))
    b.load_state_dict(a.state_dict())
    obs = torch.randn(16, 4)
    for q in (a, b):
        (scale * q(obs).square().sum()).backward()
    a.net[0].bias.grad = None  # a parameter without a gradient is skipped by both
    b.net[0].bias.grad = None
    torch.nn.utils.clip_grad_norm_(a.parameters(), 1.0)
    fast_paths.clip_grad_norm(list(b.parameters()), 1.0)
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert (pa.grad is None) == (pb.grad is None)
        assert pa.grad is None or torch.equal(pa.grad, pb.grad)


# --- the numpy actor -----------------------------------------------------------------------
def test_numpy_greedy_is_torchs_argmax_and_follows_in_place_copies():
    torch.manual_seed(0)
    q = QNetwork(10, 7, (64, 64))
    greedy = fast_paths.NumpyGreedy(q)
    x = np.random.default_rng(1).random((256, 10), dtype=np.float32)
    with torch.no_grad():
        np.testing.assert_array_equal(greedy(x), q(torch.from_numpy(x)).argmax(1).numpy())
        before = greedy(x)
        for p in q.parameters():
            p.mul_(-1.5)
        assert not np.array_equal(greedy(x), before)
        np.testing.assert_array_equal(greedy(x), q(torch.from_numpy(x)).argmax(1).numpy())
    with pytest.raises(ValueError, match="float32 weights on the CPU.*--no-numpy-actor"):
        fast_paths.NumpyGreedy(QNetwork(10, 7, (8,)).double())


def test_numpy_actor_switch_reaches_the_async_actor_only(tmp_path):
    from mjdrive.train.runs.build import build_run

    for mode, switch, want in [("async", True, True), ("async", False, False)]:
        cfg = TrainConfig(env_id="CartPole-v1", runs_dir=str(tmp_path), name=f"{mode}{switch}",
                          num_envs=2, mode=mode, numpy_actor=switch, tensorboard=False,
                          progress=False, device="cpu")  # fmt: skip
        run = build_run(cfg, resume=False, env_fn=None, actor_on_cpu=True)
        try:
            assert run.actor.numpy_greedy is want
        finally:
            run.close()
    cfg = TrainConfig(env_id="CartPole-v1", runs_dir=str(tmp_path), name="sync", num_envs=2,
                      tensorboard=False, progress=False, device="cpu")  # fmt: skip
    run = build_run(cfg, resume=False, env_fn=None)
    try:
        assert run.actor.numpy_greedy is False  # the sync loop keeps the torch forward
    finally:
        run.close()


# --- switches that cannot run, and bad values ----------------------------------------------
def test_compile_update_without_a_compiler_says_why_and_how_to_go_on(monkeypatch):
    monkeypatch.setattr(fast_paths.shutil, "which", lambda name: None)
    why = fast_paths.compile_unavailable("cpu")
    assert "C++ compiler" in why and "--no-compile-update" in why
    with pytest.raises(ValueError, match="compile_update.*C\\+\\+ compiler.*--no-compile-update"):
        _cfg(compile_update=True, device="cpu").validate()
    with pytest.raises(fast_paths.CompileUnavailable, match="C\\+\\+ compiler"):
        Learner(_cfg(compile_update=True), 4, 3)
    _cfg(compile_update=False, device="cpu").validate()  # off: no compiler needed


@pytest.mark.parametrize("switch", ["fused_adam", "fast_clip", "layer_cache", "numpy_actor"])
def test_a_switch_that_is_no_boolean_is_a_clear_error(switch):
    with pytest.raises(ValueError, match=f"'{switch}'.*true or false.*--no-"):
        _cfg(**{switch: 1}).validate()


def test_switches_name_real_config_fields():
    fields = TrainConfig().to_dict()
    assert set(fast_paths.SWITCHES) <= set(fields)
    assert TrainConfig(**fast_paths.REFERENCE).validate()


@pytest.mark.slow
def test_compiled_update_learns_what_the_eager_one_does():
    if fast_paths.compile_unavailable("cpu"):
        pytest.skip(fast_paths.compile_unavailable("cpu"))
    batches = _batches(n=8)
    eager, eager_losses = _train(_cfg(), batches)
    compiled, compiled_losses = _train(_cfg(compile_update=True), batches)
    np.testing.assert_allclose(compiled_losses, eager_losses, rtol=1e-4)
    for a, b in zip(_params(compiled), _params(eager), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
