"""Fixtures of the simulator's pure-core tests."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fpj_sim.core.config import MachineConfig
from fpj_sim.core.sensors import SensorConfig


@pytest.fixture
def quiet_config() -> MachineConfig:
    """No sensor noise, no run-out: deterministic exact signals."""
    cfg = MachineConfig(sensors=SensorConfig(noise_scale=0.0))
    return replace(cfg, force=replace(cfg.force, runout_amplitude_mm=0.0))
