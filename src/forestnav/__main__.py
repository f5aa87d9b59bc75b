"""``python -m forestnav``: the same as the ``forestnav`` command."""

import sys

from forestnav.cli.main import main

sys.exit(main())
