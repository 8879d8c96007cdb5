"""Errors of fpj_studies (the bag errors live in :mod:`fpj_recording.bag.errors`)."""

from __future__ import annotations

from fpj_recording.bag.errors import BagError

__all__ = [
    "BagError",
    "CampaignError",
    "EngineError",
    "ForceIdentificationError",
    "GraphError",
    "StudiesError",
    "StudyError",
]


class StudiesError(ValueError):
    """Base error of the fpj_studies runners (a ``ValueError``)."""


class GraphError(StudiesError):
    """The in-process graph could not run a weld (rejected job, timeout, missing node)."""


class CampaignError(StudiesError):
    """A campaign definition or run is invalid."""


class ForceIdentificationError(StudiesError):
    """The step-test data cannot identify the force model."""


class EngineError(StudiesError):
    """The weld engine could not run a study (cluster, domains, a task that failed)."""


class StudyError(StudiesError):
    """A study definition, its uncertainty model or its output folder is invalid."""
