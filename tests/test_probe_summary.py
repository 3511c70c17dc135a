"""mjdrive.analysis.probe_summary: the lines the docs quote, from a fabricated run folder."""

from helpers import TRAVERSE, make_run

from mjdrive.analysis import probe_summary


def test_near_start_and_fine_tuning_lines(tmp_path, capsys):
    run = make_run(tmp_path / "runs", "dynamic-s0", "dynamic", 0, TRAVERSE)
    probe_summary.main([str(run), "--by", "env_steps", "--window", "500", "--until", "1000"])
    out = capsys.readouterr().out
    # make_run: every episode starts at arc length 0; the first traversal is the eval of
    # episode 60, after which 40 episodes of 10 m ran at 1 s each
    assert "began within 25 m of the fixed start: 100 (100.00%)" in out
    assert (
        "after the first traversal (episode 60): 40 episodes, mean distance 10 m, "
        "1.0 s of wall time each"
    ) in out
    assert "10 greedy evals (median" in out and "4 completed)" in out


def test_lap_and_starts_lines(tmp_path, capsys):
    """The fastest lap per window; with --eval-starts the median starts completed and the
    evaluations that completed the fixed start and every start."""
    import json

    from helpers import write_csv

    from mjdrive.run_folder import EVAL_COLUMNS, EVAL_STARTS_COLUMNS, read_rows

    run = make_run(tmp_path / "runs", "dynamic-s0", "dynamic", 0, TRAVERSE)
    probe_summary.main([str(run), "--window", "50", "--until", "100"])
    out = capsys.readouterr().out
    # TRAVERSE: laps 2.0, 1.8, 1.5 at episodes 60, 70, 90 (wall 60.5-90.5; 100.5 is past 100)
    assert "fastest lap (sim min):           -   1.50" in out
    # the window's evaluations: 10, 30, 80, 150 m, then 170, 174, 174, 50, 174 m
    assert "best greedy distance (m):      150    174" in out
    assert "median greedy distance (m):     55    174" in out
    assert "starts completed" not in out  # no --eval-starts in this run
    cfg = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**cfg, "eval_starts": 2}))
    rows = read_rows(run / "eval.csv")
    for i, r in enumerate(rows):  # episodes 60 and 90 complete every start
        r.update(starts_distance=10.0, starts_completed=2 if i in (5, 8) else i % 2)
    write_csv(run / "eval.csv", EVAL_COLUMNS + EVAL_STARTS_COLUMNS, rows)
    probe_summary.main([str(run), "--window", "50", "--until", "100"])
    out = capsys.readouterr().out
    # windows (0, 50] and (50, 100]: starts 0, 1, 0, 1 and 0, 2, 0, 1, 2
    assert "starts completed (median):     0.5    1.0" in out
    assert "evals completing all 3:          0      2" in out
