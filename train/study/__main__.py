"""``python -m mjdrive.train.study`` is ``mjdrive-reproduce``."""

import sys

from mjdrive.train.study.cli import main

sys.exit(main())
