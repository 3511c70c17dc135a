"""mjdrive-plot on run folders fabricated with the documented columns (docs/ARCHITECTURE.md)."""

from __future__ import annotations

import csv
import json
import math

import imageio.v3 as iio
import numpy as np
import pytest

from mjdrive.analysis import plots, training_curves
from mjdrive.centerline import Track

METRICS = [
    "episode", "env_steps", "start_arc_length", "distance", "checkpoints", "collision", "goal",
    "return", "r_goal", "r_col", "r_cp", "r_rev", "r_time", "sim_time", "epsilon", "wall_time",
]  # fmt: skip
EVAL = [
    "episode",
    "env_steps",
    "distance",
    "completed",
    "completion_time_min",
    "return",
    "wall_time",
]


def _write_run(folder, start: str, episodes: int = 60, traversal_from: int | None = None):
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(
        json.dumps({"name": folder.name, "start": start, "track": "oval", "seed": 0})
    )
    rng = np.random.default_rng(0)
    with open(folder / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(METRICS)
        for k in range(1, episodes + 1):
            dist = 20 + 2 * k * rng.uniform(0.5, 1.0)
            s0 = 0.0 if start == "fixed" else rng.uniform(0, 150)
            eps = 1.0 if k <= 10 else max(0.05, 0.95 * (1 - (k - 10) / 50) ** 2)
            w.writerow([k, 50 * k, s0, f"{dist:.3f}", int(dist // 25), 1, 0, -90.0, 0, -100,
                        int(dist // 25), 0, -0.5, 5.0, f"{eps:.6g}", 0.1 * k])  # fmt: skip
    with open(folder / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EVAL)
        for k in range(10, episodes + 1, 10):
            done = traversal_from is not None and k >= traversal_from
            minutes = f"{1.0 - 0.01 * k:.4g}" if done else ""
            w.writerow([k, 50 * k, 170.0 if done else 3.0 * k, int(done), minutes, 0.0, k])
    s = np.linspace(0, 100, 50)
    np.savez(folder / "eval_trajectory_best.npz", x=np.cos(s / 30), y=np.sin(s / 30), arc_length=s)
    return folder


def _png_ok(path) -> np.ndarray:
    assert path.exists() and path.stat().st_size > 5_000, path
    image = iio.imread(path)
    assert image.ndim == 3 and image.shape[0] > 200 and image.std() > 5
    return image


def test_cli_writes_every_figure(tmp_path, capsys):
    a = _write_run(tmp_path / "runs" / "fixed-s0", "fixed")
    b = _write_run(tmp_path / "runs" / "dynamic-s0", "dynamic", traversal_from=30)
    out = tmp_path / "figs"
    plots.main([str(a), str(b), "-o", str(out), "--window", "10"])
    printed = capsys.readouterr().out.split()
    names = {"distance.png", "epsilon.png", "completion_time.png",
             "track_map_fixed-s0.png", "track_map_dynamic-s0.png"}  # fmt: skip
    assert {p.split("/")[-1] for p in printed} == names
    for name in names:
        _png_ok(out / name)


def test_runs_are_labelled_by_start_protocol(tmp_path):
    a = plots.load_run(_write_run(tmp_path / "a", "fixed"))
    b = plots.load_run(_write_run(tmp_path / "b", "dynamic"))
    c = plots.load_run(_write_run(tmp_path / "c", "dynamic"))
    c.config["seed"] = 1
    assert training_curves.run_labels([a, b]) == ["fixed start", "dynamic start"]
    assert training_curves.run_labels([b, c]) == [
        "dynamic start (seed 0)",
        "dynamic start (seed 1)",
    ]


def test_csv_columns_are_read_as_numbers(tmp_path):
    run = plots.load_run(_write_run(tmp_path / "r", "dynamic", episodes=40, traversal_from=20))
    assert run.metrics["episode"].tolist() == list(range(1, 41))
    assert run.eval["completed"].tolist() == [0, 1, 1, 1]
    assert math.isnan(run.eval["completion_time_min"][0])  # empty cell before the traversal
    assert run.trajectory is not None and set(run.trajectory) == {"x", "y", "arc_length"}
    assert run.protocol == "dynamic" and run.label == "dynamic start"


def test_completion_time_without_a_traversal_says_so(tmp_path):
    run = plots.load_run(_write_run(tmp_path / "r", "fixed"))
    path = training_curves.plot_completion_time([run], tmp_path / "ct.png")
    _png_ok(path)
    fig_text = _figure_texts(training_curves.plot_completion_time, [run], tmp_path / "ct2.png")
    assert any("no full traversal yet" in t for t in fig_text)


def _figure_texts(fn, *args):
    """Texts of the figure `fn` draws (captured before it is closed)."""
    import matplotlib.pyplot as plt

    texts = []
    original = plt.close

    def capture(fig=None):
        if fig is not None:
            texts.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        original(fig)

    plt.close = capture
    try:
        fn(*args)
    finally:
        plt.close = original
    return texts


def test_moving_average():
    values = np.array([0.0, 2.0, 4.0, 6.0])
    np.testing.assert_allclose(plots.moving_average(values, 2), [0.0, 1.0, 3.0, 5.0])
    np.testing.assert_allclose(plots.moving_average(values, 10), [0.0, 1.0, 2.0, 3.0])
    assert plots.moving_average(np.empty(0), 5).size == 0


def test_plot_track_map(tmp_path):
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    track = Track.from_points(
        np.c_[100 + 60 * np.cos(theta), 100 + 40 * np.sin(theta)], name="ring"
    )
    _png_ok(plots.plot_track_map(track, tmp_path / "ring.png", marks_every=50))
    _png_ok(plots.plot_track_map("oval", tmp_path / "oval.png"))


def test_missing_run_folder_is_a_clear_error(tmp_path):
    with pytest.raises(SystemExit):
        plots.main([str(tmp_path / "nope"), "-o", str(tmp_path / "figs")])


def test_folder_without_a_run_exits_2_saying_what_it_looked_for(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit) as info:
        plots.main([str(empty), "-o", str(tmp_path / "figs")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "looked for config.json or metrics.csv" in err
    assert not (tmp_path / "figs").exists()  # no empty figures
    _write_run(tmp_path / "runs" / "a", "fixed")
    with pytest.raises(SystemExit):
        plots.main([str(tmp_path / "runs"), "-o", str(tmp_path / "figs")])  # runs/, not runs/a
    assert "it holds the run folders ['a']" in capsys.readouterr().err
