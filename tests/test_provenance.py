"""The code and machine records of mjdrive.provenance."""

import shutil
import subprocess

import pytest

import mjdrive
from mjdrive.provenance import code_info, machine_info, source_root

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="needs the git binary")


def _git(root, *args):
    return subprocess.run(
        ["git", "-C", str(root), *args], capture_output=True, text=True, check=True
    ).stdout.strip()


@needs_git
def test_a_checkout_reports_its_commit_and_local_changes(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "a.txt").write_text("one\n")
    _git(repo, "add", "a.txt")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    info = code_info(repo)
    assert info == {
        "mjdrive": mjdrive.__version__,
        "git_commit": _git(repo, "rev-parse", "HEAD"),
        "git_dirty": False,
    }
    (repo / "a.txt").write_text("two\n")  # a tracked file changed
    assert code_info(repo)["git_dirty"] is True
    (repo / "a.txt").write_text("one\n")
    (repo / "new.txt").write_text("untracked\n")  # untracked files do not count
    assert code_info(repo)["git_dirty"] is False


@needs_git
def test_a_folder_inside_another_repository_reports_no_commit(tmp_path):
    """An installed package under some repository's tree (its site-packages has no .git) must
    not take that repository's commit for its own."""
    _git(tmp_path, "init", "-q")
    inner = tmp_path / "site-packages"
    inner.mkdir()
    assert code_info(inner) == {
        "mjdrive": mjdrive.__version__,
        "git_commit": None,
        "git_dirty": None,
    }


@needs_git
def test_this_install_reports_the_commit_of_its_checkout():
    root = source_root()
    info = code_info()
    if (root / ".git").exists():  # an editable install of a checkout (the tests' own)
        assert info["git_commit"] == _git(root, "rev-parse", "HEAD")
    else:  # a wheel in site-packages
        assert info["git_commit"] is None


def test_machine_info_names_the_versions():
    info = machine_info()
    assert info["cpu_count"] >= 1 and info["python"]
    assert set(info) >= {"platform", "torch", "mujoco", "dm-control", "ray"}


def test_a_fresh_start_replaces_the_records_of_an_earlier_run(tmp_path):
    from mjdrive.run_folder import append_provenance, read_provenance

    assert read_provenance(tmp_path) == []  # a run folder from before provenance.json
    append_provenance(tmp_path, {"n": 1}, fresh=True)
    append_provenance(tmp_path, {"n": 2}, fresh=False)  # a resume
    assert [r["n"] for r in read_provenance(tmp_path)] == [1, 2]
    append_provenance(tmp_path, {"n": 3}, fresh=True)  # the run starts over
    assert [r["n"] for r in read_provenance(tmp_path)] == [3]


def test_an_unreadable_provenance_file_does_not_stop_a_resume(tmp_path):
    from mjdrive.run_folder import PROVENANCE, append_provenance, read_provenance

    (tmp_path / PROVENANCE).write_text("{not json")
    append_provenance(tmp_path, {"n": 2}, fresh=False)
    old, new = read_provenance(tmp_path)
    assert "could not be read" in old["unreadable"] and new == {"n": 2}
