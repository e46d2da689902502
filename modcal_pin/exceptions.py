"""The one error family of modcal_pin.

Every error a user can cause (a bad file, an unknown name, a value out of range) is a
:class:`ModcalError` whose message names the bad value and says what is allowed. The CLI
prints that message on one line and exits 1.
"""


class ModcalError(Exception):
    """Base class of all errors raised for bad input or an impossible request."""


class InvalidValueError(ModcalError, ValueError):
    """A value has the wrong shape, unit, range or format."""


class UnknownNameError(ModcalError, KeyError):
    """A joint, frame, robot, module or parameter name that does not exist."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun in its number, for messages: "1 entry", "3 entries", "0 measurements"."""
    if plural is None:
        plural = (
            noun[:-1] + "ies" if noun.endswith("y") and noun[-2:-1] not in "aeiou" else noun + "s"
        )
    return f"{n} {noun if n == 1 else plural}"
