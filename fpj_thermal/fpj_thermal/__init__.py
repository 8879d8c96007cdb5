"""1D FDM multi-layer estimator of the joining temperature T_J and its feed-forward."""

from __future__ import annotations
