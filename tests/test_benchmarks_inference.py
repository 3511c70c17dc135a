"""Smoke test of benchmarks/inference_speed.py: every backend decides and reports a latency."""

from __future__ import annotations

import json

import pytest

from benchmarks import inference_speed

pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:torch"),
    pytest.mark.filterwarnings("ignore:You are using the legacy TorchScript-based ONNX export"),
]


def test_inference_speed_reports_each_backend(tmp_path, capsys):
    out = tmp_path / "speed.json"
    report = inference_speed.main(
        ["--decisions", "30", "--warmup", "5", "--states", "40", "--json", str(out)]
    )
    assert set(report["results"]) == {
        "torch",
        "onnxruntime_fp32",
        "onnxruntime_int8",
        "numpy_float64",
    }
    for r in report["results"].values():
        assert 0 < r["median_us"] <= r["p99_us"] and r["decisions"] == 30
    assert json.loads(out.read_text())["machine"]["cores"] >= 1
    assert "onnxruntime_int8" in capsys.readouterr().out
