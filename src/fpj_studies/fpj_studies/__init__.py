"""fpj studies on the simulated machine: graph, main job, campaign, faults, Monte Carlo."""

from __future__ import annotations
