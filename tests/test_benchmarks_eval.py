"""Smoke test of benchmarks/eval_cost.py: both variants drive the same starts and report."""

from __future__ import annotations

import json

from benchmarks import eval_cost


def test_eval_cost_drives_the_same_starts_both_ways(tmp_path, capsys):
    out = tmp_path / "cost.json"
    args = ["--track", "oval", "--starts", "3", "--repeats", "1", "--time-limit", "15"]
    assert eval_cost.main([*args, "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["best"]) == {"paused", "stepped"}
    steps = report["drive_steps"]
    assert len(steps) == 3 and max(steps) <= 150
    assert report["best"]["paused"]["car_steps"] == sum(steps)
    assert report["best"]["stepped"]["car_steps"] == 3 * max(steps)
    assert "stepped / paused CPU" in capsys.readouterr().out
