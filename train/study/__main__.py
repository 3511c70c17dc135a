"""``python -m mjdrive.train.study`` is ``mjdrive-reproduce``."""

import sys

from .cli import main

sys.exit(main())
