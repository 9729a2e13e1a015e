"""``python -m posture.cli``: the ``posture`` command line."""

import sys

from posture.cli import main

sys.exit(main())
