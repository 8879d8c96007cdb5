"""Errors of fpj_control: one base error (a ``ValueError``) and specific ones below it."""

from __future__ import annotations


class ControlError(ValueError):
    """Base error of fpj_control (a ``ValueError``, so parameter validation rejects it)."""


class MpcConfigError(ControlError):
    """An MPC configuration is inconsistent (sizes, horizons, crossed bounds, weights)."""


class MpcDataError(ControlError):
    """Step data handed to the MPC has the wrong shape."""


class ModelParameterError(ControlError):
    """Parameters of a process model are invalid (e.g. ``tau <= 0``)."""


class ModelFileError(ControlError):
    """A model parameter file cannot be read or has the wrong format."""


class ControllerConfigError(ControlError):
    """A controller configuration (filters, estimator, limits) is inconsistent."""
