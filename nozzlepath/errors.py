"""The one error hierarchy of nozzlepath: every refusal the library makes is one of these."""


class NozzlePathError(Exception):
    """Base of every error nozzlepath raises on purpose."""


class InputError(NozzlePathError, ValueError):
    """A bad input value: the message names the value and the valid range or choices (CLI exit 2)."""


class SurfaceError(InputError):
    """The design surface (Z-map) cannot be read or is not a valid height map."""


class SurfaceWarning(UserWarning):
    """A surface input that is read but deserves a look (open mesh edges, a colour image taken as grey)."""


class NozzleError(InputError):
    """A nozzle geometry field is out of range or inconsistent with another."""


class ParameterError(InputError):
    """A planning, extrusion, simulation or tuning parameter is out of range."""


class GCodeError(InputError):
    """G-code that cannot be read or simulated; the message names the line."""


class OutputError(InputError):
    """An output file that would overwrite an input, or that cannot be written (CLI exit 2, nothing written)."""


def reason(exc: BaseException) -> str:
    """What a library's exception says, or its class's name where it says nothing (a bare ``IndexError``)."""
    return str(exc).strip() or type(exc).__name__


class UnprintableError(NozzlePathError):
    """The nozzle cannot reach the whole design surface (CLI exit 3); carries the printability report."""

    def __init__(self, message, report=None):
        super().__init__(message)
        self.report = report


class CollisionError(NozzlePathError):
    """A written file whose self-check finds a move pressing into material laid before it (CLI exit 4, nothing
    written); carries the self-check report."""

    def __init__(self, message, report=None):
        super().__init__(message)
        self.report = report
