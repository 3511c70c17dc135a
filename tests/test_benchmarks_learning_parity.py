"""benchmarks/learning_parity.py on two hand-made study folders: the bins, the per-seed means,
the gap against the seed spread, under the labels given."""

import json

import pytest

from benchmarks import learning_parity


def _study(root, runs):
    for name, rows in runs.items():
        d = root / "runs" / name
        d.mkdir(parents=True)
        lines = ["episode,env_steps,distance,completed,completion_time_min,return,wall_time"]
        lines += [f"{k},{steps},{dist},{int(dist >= 100)},,0,0" for k, (steps, dist) in
                  enumerate(rows)]  # fmt: skip
        (d / "eval.csv").write_text("\n".join(lines) + "\n")
    return root


def test_bins_means_and_gap_under_the_given_labels(tmp_path, capsys):
    a = _study(tmp_path / "a", {"s0": [(50, 10), (150, 30)], "s1": [(60, 20), (160, 40)]})
    b = _study(tmp_path / "b", {"s0": [(50, 20), (150, 40)], "s1": [(60, 30), (160, 100)]})
    out = tmp_path / "parity.json"
    assert learning_parity.main([str(a), str(b), "--labels", "reference", "defaults",
                                 "--bins", "100", "200", "--json", str(out)]) == 0  # fmt: skip
    res = json.loads(out.read_text())
    assert res["reference"]["runs"]["s0"]["bins"] == [10.0, 30.0]
    assert res["reference"]["mean_of_seeds"] == pytest.approx(25.0)  # (20 + 30) / 2
    assert res["defaults"]["mean_of_seeds"] == pytest.approx(47.5)  # (30 + 65) / 2
    assert res["gap_m"] == pytest.approx(22.5)
    assert res["defaults"]["runs"]["s1"]["completed"] == 1
    text = capsys.readouterr().out
    assert "defaults - reference = +22 m" in text or "defaults - reference = +23 m" in text


def test_the_same_label_twice_is_refused(tmp_path):
    a = _study(tmp_path / "a", {"s0": [(50, 10)]})
    with pytest.raises(SystemExit):
        learning_parity.main([str(a), str(a), "--labels", "x", "x"])
