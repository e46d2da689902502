"""``python -m modcal_pin.cli``: the ``modcal`` command."""

import sys

from .entry import main

sys.exit(main())
