"""``python -m modcal_pin.cli``: the ``modcal`` command."""

import sys

from .commands import main

sys.exit(main())
