"""Simulated friction press joining machine (plant physics, weld cycle, sensors)."""

from __future__ import annotations
