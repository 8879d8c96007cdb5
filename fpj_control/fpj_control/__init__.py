"""Model-predictive force and temperature control of friction press joining."""

from __future__ import annotations
