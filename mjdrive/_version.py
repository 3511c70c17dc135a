"""The mjdrive version, read by pyproject.toml and ``mjdrive.__version__``."""

__version__ = "0.2.0"
