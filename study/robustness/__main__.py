"""``python -m study.robustness``: see :mod:`study.robustness.cli`."""

import sys

from study.robustness.cli import main

sys.exit(main())
