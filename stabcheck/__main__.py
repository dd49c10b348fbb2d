"""``python -m stabcheck``: see :mod:`stabcheck.cli`."""

import sys

from stabcheck.cli import main

sys.exit(main())
