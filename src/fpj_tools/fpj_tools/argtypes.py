"""Argparse types shared by the fpj command lines: each refuses a bad value in one line."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

#: the weld seed is a ``uint32`` of ``WeldJob.msg``
SEED_MAX = 2**32 - 1


def finite_float(text: str) -> float:
    """An argparse type: a finite number (NaN and inf are refused, never read as "default")."""
    try:
        value = float(text)
    except ValueError:
        msg = f"not a number: {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not math.isfinite(value):
        msg = f"must be a finite number, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return value


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            msg = f"not an integer: {text!r}"
            raise argparse.ArgumentTypeError(msg) from None
        if not low <= value <= high:
            msg = f"must lie in [{low}, {high}], got {value}"
            raise argparse.ArgumentTypeError(msg)
        return value

    return parse


#: a seed of one weld: 0 .. 2^32 - 1
seed_int = bounded_int(0, SEED_MAX)


def float_above(low: float, *, inclusive: bool = False, unit: str = "") -> Callable[[str], float]:
    """An argparse type: a finite number ``> low`` (``>= low`` when ``inclusive``)."""
    relation = ">=" if inclusive else ">"
    suffix = f" {unit}" if unit else ""

    def parse(text: str) -> float:
        value = finite_float(text)
        if value < low or (value == low and not inclusive):
            msg = f"must be {relation} {low:g}{suffix}, got {text!r}"
            raise argparse.ArgumentTypeError(msg)
        return value

    return parse


def float_between(low: float, high: float, unit: str) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[low, high]`` (``unit`` names it in the error)."""

    def parse(text: str) -> float:
        value = finite_float(text)
        if not low <= value <= high:
            msg = f"must lie in [{low:g}, {high:g}] ({unit}), got {text}"
            raise argparse.ArgumentTypeError(msg)
        return value

    return parse
