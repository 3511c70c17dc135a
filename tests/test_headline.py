"""The headline figure (mjdrive.analysis.headline) on a small fabricated study summary."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

from mjdrive.analysis import headline

STEPS = [1e5, 2e5, 3e5, 4e5]
FIXED = {"iqm": [10.0, 200.0, 450.0, 800.0], "ci_low": [5.0, 100.0, 300.0, 600.0],
         "ci_high": [20.0, 300.0, 700.0, 1000.0]}  # fmt: skip
DYNAMIC = {"iqm": [50.0, 900.0, 1000.0, 1000.0], "ci_low": [20.0, 500.0, 1000.0, 1000.0],
           "ci_high": [90.0, 1000.0, 1000.0, 1000.0]}  # fmt: skip


def _summary() -> dict:
    runs = [
        {"run": f"{p}-s{s}", "protocol": p, "seed": s, "max_distance": 500.0 + s,
         "env_steps": steps, "traversals": int(p == "dynamic")}
        for p, steps in (("fixed", 4e5), ("dynamic", 2.5e5))
        for s in range(3)
    ]  # fmt: skip
    return {
        "track_length_m": 1000.0,
        "runs": runs,
        "statistics": {"curve": {"env_steps": STEPS, "fixed": FIXED, "dynamic": DYNAMIC}},
    }


def _line(ax, gid):
    (line,) = [ln for ln in ax.lines if ln.get_gid() == gid]
    return line


def _band(ax, gid) -> tuple[np.ndarray, np.ndarray]:
    """The band's lower and upper edge, from the fill_between polygon's vertices."""
    (band,) = [c for c in ax.collections if c.get_gid() == gid]
    xy = band.get_paths()[0].vertices
    x = np.asarray(STEPS) / 1e6
    lows, highs = [], []
    for xi in x:
        ys = xy[np.isclose(xy[:, 0], xi), 1]
        lows.append(ys.min())
        highs.append(ys.max())
    return np.array(lows), np.array(highs)


def test_headline_writes_the_figure_and_plots_the_input_numbers(tmp_path):
    out = tmp_path / "figs" / "headline.png"
    h = headline.plot_headline(_summary(), out)
    assert out.is_file() and iio.imread(out).ndim == 3
    ax = h.axes
    for name, curve in (("fixed", FIXED), ("dynamic", DYNAMIC)):
        line = _line(ax, name)
        np.testing.assert_allclose(line.get_xdata(), np.asarray(STEPS) / 1e6)
        np.testing.assert_allclose(line.get_ydata(), curve["iqm"])
        assert line.get_label() == f"{name} start (3 seeds)"
        low, high = _band(ax, f"{name} band")
        np.testing.assert_allclose(low, curve["ci_low"])
        np.testing.assert_allclose(high, curve["ci_high"])
        np.testing.assert_allclose(h.center[name], curve["iqm"])
        assert h.seeds[name] == 3
    np.testing.assert_allclose(_line(ax, "track").get_ydata(), [1000.0, 1000.0])
    assert h.run_env_steps["dynamic"] == [2.5e5] * 3 and all(h.run_completed["dynamic"])
    assert "fixed start" in ax.get_title() and "IQM" in ax.get_title()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["dynamic start (3 seeds)", "fixed start (3 seeds)"]


def test_cli_reads_a_results_folder(tmp_path, capsys):
    (tmp_path / "summary.json").write_text(json.dumps(_summary()))
    out = tmp_path / "h.png"
    assert headline.main([str(tmp_path), "--out", str(out)]) == 0
    assert out.is_file()
    printed = capsys.readouterr().out
    assert "fixed: 3 seeds" in printed and "800 m at 0.40 M" in printed


def test_summary_without_the_curve_is_a_clear_error(tmp_path, capsys):
    s = _summary()
    s["statistics"] = {"curve": {}}
    with pytest.raises(ValueError, match="no statistics.curve"):
        headline.plot_headline(s)
    path = tmp_path / "summary.json"
    del s["statistics"]
    path.write_text(json.dumps(s))
    with pytest.raises(SystemExit) as exc:
        headline.main([str(path), "--out", str(tmp_path / "h.png")])
    assert exc.value.code == 2
    assert "no statistics.curve" in capsys.readouterr().err
    assert not (tmp_path / "h.png").exists()


def test_mismatched_curve_and_missing_file_are_errors(tmp_path):
    s = _summary()
    s["statistics"]["curve"]["fixed"]["iqm"] = [1.0, 2.0]
    with pytest.raises(ValueError, match=r"statistics.curve\['fixed'\]: \[2, 4, 4\] values"):
        headline.headline_data(s)
    with pytest.raises(FileNotFoundError, match="no summary.json"):
        headline.load_summary(tmp_path)
