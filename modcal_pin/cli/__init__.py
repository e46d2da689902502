"""The ``modcal`` command line: the entry point (:mod:`.entry`), the grammar (:mod:`.parser`), the
commands (:mod:`.commands` and one module per family) and the demo (:mod:`.demo`). The only part
of the package that parses argv, prints and exits."""

from .entry import main

__all__ = ["main"]
