"""``python -m hpdob_fmu`` is the ``hpdob-fmu`` command."""

import sys

from .cli import main

sys.exit(main())
