"""``python -m devlearn``: the same as the ``devlearn`` command."""

import sys

from devlearn.app.cli import main

sys.exit(main())
