"""Errors of fpj_tools (the bag errors live in :mod:`fpj_recording.bag.errors`)."""

from __future__ import annotations


class ToolsError(ValueError):
    """Base error of the fpj_tools command-line tools (a ``ValueError``)."""
