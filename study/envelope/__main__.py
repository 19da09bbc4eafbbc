"""``python -m study.envelope``: see :mod:`study.envelope.session`."""

import sys

from study.envelope.session import main

sys.exit(main())
