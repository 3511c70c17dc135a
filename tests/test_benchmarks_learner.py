"""benchmarks/learner_speed.py and benchmarks/sync_parity.py: the FLOP count by hand, the
diff that ignores the clock and nothing else, and (slow) a tiny run of each variant."""

import json

import pytest
import torch
from mjdrive.train.agent import fast_paths

from benchmarks import learner_speed, sync_parity


def test_flops_of_one_update_counted_by_hand():
    f = learner_speed.update_flops(128, [10, 256, 256, 7], double_dqn=True)
    forward = 2 * 128 * (10 * 256 + 256 * 256 + 256 * 7)
    assert f["forward"] == forward
    # backward: weight grads of 3 layers + input grads of the last 2 (not of the observation)
    assert f["backward"] == 2 * 128 * (2 * (10 * 256 + 256 * 256 + 256 * 7) - 10 * 256)
    assert f["update"] == 3 * forward + f["backward"]
    assert learner_speed.update_flops(128, [10, 256, 256, 7], False)["forwards"] == 2


def test_the_benchmarks_reference_is_fast_paths_reference():
    assert learner_speed.REFERENCE == fast_paths.REFERENCE  # written out: no torch import there
    assert set(learner_speed.UPDATE_SWITCHES) <= set(fast_paths.SWITCHES)


def _csv(path, rows):
    path.write_text("\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def test_sync_parity_ignores_the_wall_time_and_nothing_else(tmp_path):
    head = ["episode", "distance", "wall_time"]
    a = _csv(tmp_path / "a.csv", [head, [1, 10.5, 0.1], [2, 11.0, 0.2]])
    b = _csv(tmp_path / "b.csv", [head, [1, 10.5, 9.9], [2, 11.0, 8.8]])
    assert sync_parity.diff_csv(a, b) is None
    c = _csv(tmp_path / "c.csv", [head, [1, 10.5, 0.1], [2, 11.000001, 0.2]])
    assert "row 2" in sync_parity.diff_csv(a, c) and "distance" in sync_parity.diff_csv(a, c)
    d = _csv(tmp_path / "d.csv", [head, [1, 10.5, 0.1]])
    assert "2 rows vs 1" in sync_parity.diff_csv(a, d)


def test_sync_parity_compares_weights_and_adam_bit_for_bit(tmp_path):
    net = torch.nn.Linear(3, 2)
    opt = torch.optim.Adam(net.parameters())
    net(torch.ones(1, 3)).sum().backward()
    opt.step()

    def save(name, bump=0.0, wall=1.0):
        sd = {k: v.clone() + bump for k, v in net.state_dict().items()}
        ck = {"q_net": sd, "q_net_target": sd, "optimizer": opt.state_dict(),
              "counters": {"updates": 1, "wall_time": wall}}  # fmt: skip
        torch.save(ck, tmp_path / name)
        return tmp_path / name

    a = save("a.pt")
    assert sync_parity.diff_checkpoints(a, save("b.pt", wall=7.0)) is None  # the clock aside
    assert "q_net.weight" in sync_parity.diff_checkpoints(a, save("c.pt", bump=1e-7))


@pytest.mark.slow
def test_learner_speed_runs_every_variant(tmp_path):
    out = tmp_path / "l.json"
    learner_speed.main(
        ["--repeats", "1", "--updates", "3", "--warmup", "2", "--no-compile", "--json", str(out)]
    )
    res = json.loads(out.read_text())
    want = {"reference", "defaults", "pieces", "gemm"}
    want |= {f"+{s}" for s in learner_speed.UPDATE_SWITCHES}
    assert set(res["updates_per_s"]) == want - {"+compile_update"}
    assert res["over_reference"]["reference"]["median"] == 1.0
    assert 0 < res["fraction_of_roofline"]["defaults"]["median"] < 1.5
