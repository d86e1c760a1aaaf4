"""The one error type pegtube raises for bad input."""

from __future__ import annotations


class PegtubeError(ValueError):
    """Invalid input to a pegtube API or CLI: the message names the value and what is allowed."""


def check_finite_positive(name: str, value: float) -> float:
    """Return ``value`` as float if it is a finite number > 0, else raise :class:`PegtubeError`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PegtubeError(f"{name}={value!r} is not a number; a finite value > 0 is required") from None
    if not (v > 0.0 and v < float("inf")):
        raise PegtubeError(f"{name}={value!r} is invalid; a finite value > 0 is required")
    return v


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as float if it is finite, else raise :class:`PegtubeError`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PegtubeError(f"{name}={value!r} is not a number; a finite value is required") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise PegtubeError(f"{name}={value!r} is invalid; a finite value is required")
    return v
