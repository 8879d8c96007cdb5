"""Axial force: contact, dead time, two poles + one zero, stiffness softening, run-out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpj_sim.core.mechanics import ForceDynamics, ForcePlant
from fpj_sim.errors import ConfigError

DT = 1e-3


def _plant(**kwargs: float) -> ForcePlant:
    return ForcePlant(ForceDynamics(**{"runout_amplitude_mm": 0.0, **kwargs}), sample_period_s=DT)


def test_no_force_above_the_surface() -> None:
    plant = _plant()
    force = plant.step_block(np.full(2000, -0.3), 5000.0, np.zeros(2000))
    assert np.all(force == 0.0)


def test_dead_time_then_unit_dc_gain() -> None:
    plant = _plant(dead_time_s=0.08)
    plant.reset(depth_mm=0.0)
    force = plant.step_block(np.full(3000, 0.4), 5000.0, np.zeros(3000))
    assert np.all(force[:81] == 0.0)  # input from sample 0 shows at sample 81 (80 delayed + 1)
    assert force[82] > 0.0
    assert force[-1] == pytest.approx(2000.0, rel=1e-6)


def test_step_response_is_two_poles_one_zero() -> None:
    dyn = ForceDynamics(dead_time_s=0.0, runout_amplitude_mm=0.0)
    plant = ForcePlant(dyn, sample_period_s=DT)
    plant.reset(depth_mm=0.0)
    force = plant.step_block(np.full(1000, 1.0), 1000.0, np.zeros(1000))
    g1, g2 = dyn.partial_fraction_gains()
    t = np.arange(1, 1001) * DT - DT  # the held input acts from sample 0
    analytic = 1000.0 * (1 - g1 * np.exp(-t / 0.15) - g2 * np.exp(-t / 0.03))
    np.testing.assert_allclose(force, analytic, atol=1e-6)
    assert g1 + g2 == pytest.approx(1.0)
    assert g1 * 0.03 + g2 * 0.15 == pytest.approx(0.05)  # zero time constant


def test_runout_frequency_and_sigma() -> None:
    plant = ForcePlant(ForceDynamics(runout_amplitude_mm=0.07), sample_period_s=DT)
    plant.reset(depth_mm=0.4)
    n_rpm = 600.0
    t = np.arange(4000) * DT
    phase = 2 * math.pi * n_rpm / 60 * t
    force = plant.step_block(np.full(4000, 0.4), 5000.0, phase)[1000:]
    spectrum = np.abs(np.fft.rfft(force - force.mean()))
    freqs = np.fft.rfftfreq(len(force), DT)
    assert freqs[np.argmax(spectrum)] == pytest.approx(n_rpm / 60, abs=0.34)
    assert 200.0 <= force.std() <= 300.0
    assert force.mean() == pytest.approx(2000.0, rel=1e-3)


def test_invalid_dynamics_rejected() -> None:
    with pytest.raises(ConfigError, match="t1 > t2"):
        ForceDynamics(pole1_tau_s=0.01, pole2_tau_s=0.03)
    with pytest.raises(ConfigError, match="tz < t1"):
        ForceDynamics(zero_tau_s=0.2)
