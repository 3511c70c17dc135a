"""Model files resolve from the installed package, from any working directory."""

import subprocess
import sys

from mjdrive import assets, scene
from mjdrive.centerline import load_track


def test_models_resolve_outside_the_checkout(tmp_path):
    code = (
        "import mjdrive, mjdrive.assets as a; p = a.models_dir(); "
        "assert (p / 'car.xml').is_file() and (p / 'tracks' / 'paper.xml').is_file(); "
        "env = mjdrive.suite.load('track', 'fixed_start'); env.reset(); print(p)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "models" in out.stdout


def test_make_track_cli_regenerates_the_committed_file(tmp_path):
    scene.main(["paper", "--out", str(tmp_path)])
    assert (tmp_path / "paper.xml").read_text() == assets.track_xml("paper").read_text()
    assert load_track("paper").name == "paper"
