"""Errors of fpj_common: one base error (a ``ValueError``), specific ones below it."""

from __future__ import annotations


class CommonError(ValueError):
    """Base error of the shared contracts (a ``ValueError`` so parameter checks reject it)."""


class MaterialError(CommonError):
    """A material combination is unknown, or a material value is inconsistent."""


class MachineProfileError(CommonError):
    """A machine profile is unknown, unreadable or has invalid limits."""
