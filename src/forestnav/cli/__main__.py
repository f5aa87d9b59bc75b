"""``python -m forestnav.cli``: the same as the ``forestnav`` command."""

import sys

from forestnav.cli.main import main

sys.exit(main())
