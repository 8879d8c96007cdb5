"""Errors of the fault campaign."""

from __future__ import annotations

from fpj_studies.errors import StudiesError


class FaultCaseError(StudiesError):
    """A fault case or campaign option is invalid (a ``ValueError``)."""
