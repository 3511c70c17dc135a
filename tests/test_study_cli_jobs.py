"""``mjdrive-reproduce --jobs``: the reference preset trains one run at a time unless told."""

import json
import os

import pytest
from mjdrive.train.study import cli, options
from mjdrive.train.study.presets import preset


def test_reference_preset_defaults_to_one_job(tmp_path):
    args, study = options.resolve(["--preset", "reference", "--out", str(tmp_path)])
    assert study.preset == "reference"
    assert args.jobs == 1 and args.jobs_default
    note = options.jobs_note(args, study)
    assert "--jobs 1" in note and "reference preset's default" in note


@pytest.mark.parametrize("jobs", ["1", "2", "3"])
def test_jobs_given_overrides_the_preset(tmp_path, jobs):
    args, study = options.resolve(["--preset", "reference", "--out", str(tmp_path), "--jobs", jobs])
    assert args.jobs == int(jobs) and not args.jobs_default
    assert "(given)" in options.jobs_note(args, study)


@pytest.mark.parametrize("argv", [[], ["--preset", "paper"], ["--preset", "quick"]])
def test_other_presets_default_to_every_core(tmp_path, argv):
    args, study = options.resolve([*argv, "--out", str(tmp_path)])
    assert study.preset in ("paper", "quick")
    assert args.jobs == (os.cpu_count() or 1) and args.jobs_default
    assert "os.cpu_count()" in options.jobs_note(args, study)


def test_aggregate_only_of_a_recorded_reference_study_defaults_to_one_job(tmp_path):
    study = preset("reference").to_dict()
    record = {"invocations": [{"command": "mjdrive-reproduce --preset reference", "study": study}]}
    (tmp_path / "reproduce.json").write_text(json.dumps(record))
    args, resolved = options.resolve(["--out", str(tmp_path), "--aggregate-only"])
    assert resolved.preset == "reference" and args.jobs == 1
    args, _ = options.resolve(["--out", str(tmp_path), "--aggregate-only", "--jobs", "2"])
    assert args.jobs == 2


def test_jobs_below_one_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        options.resolve(["--preset", "reference", "--out", str(tmp_path), "--jobs", "0"])
    assert exc.value.code == 2
    assert "--jobs must be >= 1" in capsys.readouterr().err


def test_main_prints_the_jobs_it_uses(tmp_path, capsys, monkeypatch):
    """main says how many runs train at once before it trains (here: nothing to train)."""
    seen = {}

    def fake_study(args, study, out, command, backend):
        seen["jobs"] = args.jobs
        return 0

    monkeypatch.setattr(cli, "_study", fake_study)
    assert cli.main(["--preset", "reference", "--out", str(tmp_path)]) == 0
    assert seen["jobs"] == 1
    assert "[reproduce] --jobs 1" in capsys.readouterr().out
