"""Validation of scalar inputs for every parameter class: one rule, one message format.

>>> number("width", "0.45", low=0, low_open=True)
0.45
>>> number("width", 0, low=0, low_open=True)
Traceback (most recent call last):
...
nozzlepath.errors.ParameterError: width must be > 0, got 0
"""

from __future__ import annotations

import math

from .errors import ParameterError


def _interval(low, low_open, high, high_open) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    return f"{'<' if high_open else '<='} {high:g}"


#: Characters of a refused value quoted in a message at most.
SHOWN_CHARS = 60


def shown(value) -> str:
    """``repr(value)``, cut to :data:`SHOWN_CHARS` characters (a refusal never echoes a whole file).

    >>> shown("x" * 100)
    "'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx... (102 characters)"
    """
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS else f"{text[:SHOWN_CHARS]}... ({len(text)} characters)"


def number(name, value, *, low=None, low_open=False, high=None, high_open=False, integer=False,
           allow_inf=False, error=ParameterError):
    """``value`` as a float (an int with ``integer``), or ``error`` naming ``name`` and the valid range.

    NaN is always refused; infinity unless ``allow_inf``. ``low``/``high`` bound the value,
    inclusively unless ``low_open``/``high_open``.
    """
    if isinstance(value, bool):
        raise error(f"{name} must be a number, got {shown(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {shown(value)}") from None
    except OverflowError:  # an integer beyond floating point
        digits = int(value.bit_length() * 0.30103) + 1
        raise error(f"{name} must be finite, got an integer of about {digits} digits") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise error(f"{name} must be finite, got {shown(value)}")
    if integer and v != int(v):
        raise error(f"{name} must be a whole number, got {shown(value)}")
    below = low is not None and (v <= low if low_open else v < low)
    above = high is not None and (v >= high if high_open else v > high)
    if below or above:
        raise error(f"{name} must be {_interval(low, low_open, high, high_open)}, got {shown(value)}")
    return int(v) if integer else v


def xy_pair(name, value, *, error=ParameterError) -> tuple[float, float]:
    """Two finite numbers (an X,Y offset in mm), or ``error`` naming ``name``."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise error(f"{name} must be two numbers X,Y in mm, got {shown(value)}") from None
    return number(name, a, error=error), number(name, b, error=error)


def parse_pair(text, name, sep=",", *, error=ParameterError, **bounds) -> tuple[float, float]:
    """'20x16' (``sep`` 'x') or '1.5,-2' -> two finite numbers; a list or tuple of two is taken as is.

    >>> parse_pair("20x16", "block", "x")
    (20.0, 16.0)
    """
    parts = list(text) if isinstance(text, (list, tuple)) else str(text).lower().replace(" ", "").split(sep)
    if len(parts) != 2:
        raise error(f"{name} must be two numbers written A{sep}B, got {shown(text)}")
    return number(name, parts[0], error=error, **bounds), number(name, parts[1], error=error, **bounds)
