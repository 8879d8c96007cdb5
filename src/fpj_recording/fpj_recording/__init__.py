"""fpj recording: the weld recorder node and the weld bag library (deployable, no simulator)."""

from __future__ import annotations
