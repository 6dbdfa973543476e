"""``python -m app.cli``: the ``millforce`` command."""

import sys

from app.cli.main import main

sys.exit(main())
