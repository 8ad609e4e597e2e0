"""``python -m memjax.cli``: the same as the ``memjax`` command."""

import sys

from . import main

sys.exit(main())
