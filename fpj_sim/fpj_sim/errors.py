"""Errors of fpj_sim: one base error (a ``ValueError``), specific ones below it."""

from __future__ import annotations


class SimError(ValueError):
    """Base error of the simulated machine (a ``ValueError`` so parameter checks reject it)."""


class ConfigError(SimError):
    """A machine, plant or sensor configuration is inconsistent."""


class UnknownMaterialError(SimError):
    """A material preset name is not one of the known presets."""


class FaultSpecError(ConfigError):
    """A fault injection specification cannot be parsed or is inconsistent."""


class LockstepError(SimError):
    """The lock-step gate was used inconsistently (e.g. an unknown participant list)."""
