"""The one place model files are resolved.

The top-level ``models/`` folder of the checkout ships inside the wheel as the package
``mjdrive.models`` (see ``pyproject.toml``), so the same lookup works from a checkout, an
editable install and a plain ``pip install .``. Nothing is downloaded at run time.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def models_dir() -> Path:
    """Folder holding ``car.xml``, ``arena.xml``, ``materials.xml`` and ``tracks/``."""
    try:
        path = Path(str(importlib.resources.files("mjdrive.models")))
        if (path / "car.xml").is_file():
            return path
    except ModuleNotFoundError:
        pass
    checkout = Path(__file__).resolve().parent.parent / "models"
    if (checkout / "car.xml").is_file():
        return checkout
    raise FileNotFoundError(
        "mjdrive's model files (car.xml, arena.xml, tracks/) were not found; reinstall the "
        "package with `pip install .` from the repository root"
    )


def tracks_dir() -> Path:
    return models_dir() / "tracks"


def track_names() -> list[str]:
    """Names of the shipped tracks (a ``tracks/<name>.csv`` each)."""
    return sorted(p.stem for p in tracks_dir().glob("*.csv"))


def track_csv(name: str) -> Path:
    return tracks_dir() / f"{name}.csv"


def track_xml(name: str) -> Path:
    """The committed, generated MJCF of a shipped track."""
    return tracks_dir() / f"{name}.xml"


def read(name: str) -> str:
    """Text of a model file, e.g. ``read("car.xml")``."""
    return (models_dir() / name).read_text(encoding="utf-8")
