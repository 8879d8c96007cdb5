"""Errors of the fault campaign."""

from __future__ import annotations

from fpj_bringup.errors import BringupError


class FaultCaseError(BringupError):
    """A fault case or campaign option is invalid (a ``ValueError``)."""
