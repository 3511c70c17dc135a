"""``python -m mjdrive.render`` was the demo CLI; it is now ``scripts/render_demo.py``."""

import sys

sys.exit(
    "python -m mjdrive.render: the demo moved to scripts/render_demo.py; run "
    "`python scripts/render_demo.py --help` from a checkout of the repository"
)
