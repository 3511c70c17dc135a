"""The reference policies shipped in the wheel: loadable without torch, complete cards, the
numpy forward pass equals torch's, and the paper-track policy still drives what it drove."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mjdrive.train.policies.eval_command import main
from mjdrive.train.policies.torch_policy import evaluate_policy, load_policy

from mjdrive import pretrained
from mjdrive.assets import track_names
from mjdrive.gym_env import ENV_IDS

FOLDER = Path(pretrained.__file__).parent
REGRESSION = "paper-dynamic"


def test_the_reference_policies_ship_and_the_files_stay_small():
    assert {REGRESSION, "technical-dynamic"} <= set(pretrained.names())
    total = sum(p.stat().st_size for p in FOLDER.iterdir() if p.suffix in (".npz", ".json"))
    assert total <= 1_000_000, f"shipped policies take {total} bytes; the budget is 1 MB"


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(ValueError, match="no pretrained policy named 'nope'") as err:
        pretrained.load("nope")
    assert REGRESSION in str(err.value)
    with pytest.raises(ValueError, match="shipped"):
        load_policy("pretrained:nope")


@pytest.mark.parametrize("name", pretrained.names())
def test_card_is_complete(name):
    p = pretrained.load(name)
    card = p.card
    assert card["name"] == name and card["format"] == pretrained.FORMAT
    assert card["eval_env_id"] in ENV_IDS and card["train_env_id"] in ENV_IDS
    assert card["eval_env_id"].endswith(f"-v{card['env_version']}")
    assert card["mjdrive_version"] and card["track"] in track_names()
    cfg = card["training"]["config"]
    assert cfg["track"] == card["track"] and cfg["hidden"] == list(p.hidden)
    r = card["greedy_result"]
    assert r["start"] == "fixed" and r["distance"] > 0 and isinstance(r["completed"], bool)
    assert (r["completion_time_min"] is not None) == r["completed"]
    assert r["command"] == f"mjdrive-eval --pretrained {name}"
    # the command as it was run: the builder module (mjdrive.train.ship before 2026-12-25)
    assert re.search(r"python -m mjdrive\.train\.(policies\.)?ship ", r["built_by"])


@pytest.mark.parametrize("name", pretrained.names())
def test_numpy_forward_equals_torch(name):
    policy = pretrained.load(name)
    torch_policy = load_policy(f"pretrained:{name}")
    obs = np.random.default_rng(0).uniform(0, 1, (500, policy.obs_dim)).astype(np.float32)
    obs[:, -1] = obs[:, -1] * 2 * np.pi - np.pi  # heading error in [-pi, pi]
    q_np = policy.q_batch(obs)
    q_t = np.stack([torch_policy.q_values(o) for o in obs])
    np.testing.assert_allclose(q_np, q_t, rtol=1e-5, atol=1e-4)
    assert np.mean(policy.act_batch(obs) == torch_policy.act_batch(obs)) >= 0.99
    assert isinstance(policy(obs[0]), int) and policy.q_values(obs[0]).shape == (7,)


def test_bad_observations_give_a_clear_error():
    policy = pretrained.load(REGRESSION)
    with pytest.raises(ValueError, match="10 entries"):
        policy(np.zeros(9))


def test_damaged_files_are_refused(tmp_path):
    p = pretrained.load(REGRESSION)
    card = {k: v for k, v in p.card.items() if k not in ("format", "name", "weights")}
    pretrained.write_files(tmp_path, "copy", p.arrays(), card)
    assert np.array_equal(
        pretrained.load_files(tmp_path, "copy").q_batch(np.ones(10)), p.q_batch(np.ones(10))
    )
    data = bytearray((tmp_path / "copy.npz").read_bytes())
    data[-200] ^= 0xFF
    (tmp_path / "copy.npz").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checksum"):
        pretrained.load_files(tmp_path, "copy")
    with pytest.raises(ValueError, match="missing"):
        pretrained.load_files(tmp_path, "other")


def test_mjdrive_eval_pretrained_writes_a_video(tmp_path, capsys):
    video = tmp_path / "lap.mp4"
    rc = main(
        [
            "--pretrained",
            REGRESSION,
            "--environment-kwargs",
            '{"time_limit": 2}',
            "--video",
            str(video),
            "--width",
            "64",
            "--height",
            "48",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "mean distance" in out
    assert video.stat().st_size > 0
    assert main(["--pretrained", "nope"]) == 2
    assert "shipped" in capsys.readouterr().err


@pytest.mark.slow
def test_pretrained_policy_drives_without_torch():
    """What a `pip install mjdrive` user has: torch cannot be imported at all."""
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "from mjdrive.train.policies.eval_command import main\n"
        f"rc = main(['--pretrained', {REGRESSION!r}, '--environment-kwargs', "
        "'{\"time_limit\": 3}', '--json'])\n"
        "assert 'torch' not in sys.modules or sys.modules['torch'] is None\n"
        "sys.exit(rc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[0])["distance"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", pretrained.names())
def test_shipped_policy_still_drives_what_it_drove_when_shipped(name):
    """The greedy drive from the fixed start, as measured on the card (paper-dynamic: a full
    lap of ~14 000 steps)."""
    policy = pretrained.load(name)
    card = policy.card
    cfg = card["training"]["config"]
    want = card["greedy_result"]
    got = evaluate_policy(
        policy,
        card["track"],
        "fixed",
        1,
        task_kwargs=cfg["task_kwargs"],
        environment_kwargs=cfg["environment_kwargs"],
        seed=0,
        trajectory=False,
    )[0]
    changed = (
        f"{card['eval_env_id']} changed: the shipped policy {name!r} drove "
        f"{want['distance']:.1f} m (completed {want['completed']}, "
        f"{want['completion_time_min']} min) when shipped with mjdrive "
        f"{card['mjdrive_version']}, now {got['distance']:.1f} m (completed {got['completed']}, "
        f"{got['completion_time_min']:.3f} min). If the change of the env is intended, bump the "
        "id's version (e.g. -v1 -> -v2; Version history in mjdrive/gym_env.py) and re-ship the "
        "policies with `python -m mjdrive.train.policies.ship`"
    )
    assert got["completed"] == want["completed"], changed
    if want["completed"]:
        assert math.isclose(
            got["completion_time_min"], want["completion_time_min"], rel_tol=0.01
        ), changed
    assert got["distance"] == pytest.approx(want["distance"], rel=0.01, abs=5.0), changed
