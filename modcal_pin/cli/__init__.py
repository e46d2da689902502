"""The ``modcal`` command line: the grammar (:mod:`.parser`), the commands (:mod:`.commands`) and
the demo (:mod:`.demo`). The only part of the package that parses argv, prints and exits."""

from .commands import main

__all__ = ["main"]
