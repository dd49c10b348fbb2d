"""``python -m stabcheck``: see :mod:`stabcheck.cli`."""

import sys

from .cli import main

sys.exit(main())
