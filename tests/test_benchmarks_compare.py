"""benchmarks/compare_commits.py and benchmarks/step_profile.py on tiny sizes: a checkout
against itself gives paired ratios near 1 and the JSON keys; no speed is asserted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks import compare_commits, step_profile

ROOT = Path(__file__).resolve().parent.parent


def test_a_checkout_against_itself(tmp_path):
    path = tmp_path / "c.json"
    argv = [str(ROOT), str(ROOT), "--track", "oval", "--repeats", "3", "--steps", "60",
            "--vector-envs", "2", "--json", str(path)]  # fmt: skip
    assert compare_commits.main(argv) == 0
    d = json.loads(path.read_text())
    names = {"gym:oval", "vector_t1:oval", "vector_t2:oval"}
    assert set(d["variants"]) == names == set(d["b_over_a"])
    for name, v in d["variants"].items():
        assert len(v["a"]) == len(v["b"]) == 3 and v["b_over_a"]["n"] == 3, name
        assert all(x > 0 for x in v["a"] + v["b"]), name
        r = v["b_over_a"]
        assert r["min"] <= r["q1"] <= r["median"] <= r["q3"] <= r["max"], name
        assert 0.5 < d["b_over_a"][name] == r["median"] < 2.0, name  # one code: near 1
    for side in ("a", "b"):  # both workers imported this checkout's mjdrive
        assert Path(d[side]["files"]["mjdrive"]).resolve().is_relative_to(ROOT)
        assert d[side]["links_made"] == [] and len(d[side]["commit"]) == 40
    assert d["machine"]["cores"] and len(d["load_average_end"]) == 3


def test_prepare_refuses_a_folder_without_mjdrive(tmp_path):
    with pytest.raises(RuntimeError, match="not a mjdrive checkout"):
        compare_commits.prepare(tmp_path, "python")


def test_link_packages_links_what_is_absent(tmp_path):
    (tmp_path / "mjdrive").mkdir()
    (tmp_path / "models").mkdir()
    (tmp_path / "train").mkdir()
    made = compare_commits.link_packages(tmp_path)
    assert len(made) == 2 and (tmp_path / "mjdrive" / "train").resolve() == tmp_path / "train"
    assert compare_commits.link_packages(tmp_path) == []  # links already there


def test_step_profile_rows():
    r = step_profile.profile("oval", calls=20, states=4, inner=2)
    assert r["geoms"] > r["wall_geoms"] > 0 and r["substeps"] == 5 and r["states"] == 4
    assert [k for k, _ in step_profile.ROWS] == list(r["us"]) or set(r["us"]) == {
        k for k, _ in step_profile.ROWS
    }
    for key, v in r["us"].items():
        assert np.isfinite(v) and (v > 0 or key == "rest"), key
    lines = step_profile.table({"oval": r})
    assert len(lines) == 2 + len(step_profile.ROWS) and "`Physics.step(5)`" in lines[3]
