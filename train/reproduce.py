"""``python -m mjdrive.train.reproduce`` is ``mjdrive-reproduce`` (:mod:`mjdrive.train.study`)."""

import sys

from .study.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
