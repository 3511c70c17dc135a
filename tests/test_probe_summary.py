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
