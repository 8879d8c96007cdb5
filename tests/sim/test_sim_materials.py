"""Material presets: derivation of the thermal plant, set-point ranges, torque calibration."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from fpj_sim.core.materials import (
    PRESETS,
    TABLE2,
    derive_thermal_params,
    get_preset,
    heat_capacity_per_area,
    loss_conductance_per_area,
    plastic_conductance_per_area,
)
from fpj_sim.core.mechanics import friction_torque_nm, softening_factor
from fpj_sim.errors import ConfigError, UnknownMaterialError


def test_three_presets_with_the_design_names() -> None:
    assert sorted(PRESETS) == ["pa6gf30_6082", "pehd_6082", "ppscf_2024"]
    with pytest.raises(UnknownMaterialError, match="unknown material 'steel'"):
        get_preset("steel")


def test_stack_properties_match_hand_calculation() -> None:
    """docs/sim.md, table "derivation": C and G per unit area."""
    pehd, pps = get_preset("pehd_6082"), get_preset("ppscf_2024")
    c_ref = heat_capacity_per_area(pehd.aluminium.layer, pehd.plastic.layer)
    g_ref = loss_conductance_per_area(pehd.aluminium.layer, pehd.plastic.layer)
    assert c_ref == pytest.approx(7389.1 + 2645.3, rel=1e-4)
    # PE-HD: the heat has not reached the backing plate (Fo = 0.084): 2 lambda / sqrt(pi a t)
    assert g_ref == pytest.approx(229.932 + 295.66, rel=1e-4)
    c_pps = heat_capacity_per_area(pps.aluminium.layer, pps.plastic.layer)
    g_pps = loss_conductance_per_area(pps.aluminium.layer, pps.plastic.layer)
    assert c_pps == pytest.approx(5053.8 + 2032.6, rel=1e-4)
    assert g_pps == pytest.approx(113.8 + 235.4, rel=1e-3)


@pytest.mark.parametrize("name", ["pa6gf30_6082", "ppscf_2024"])
def test_derived_presets_follow_eq8_eq9_scaling(name: str) -> None:
    ref, preset = get_preset("pehd_6082"), get_preset(name)
    stack = (preset.aluminium.layer, preset.plastic.layer)
    ref_stack = (ref.aluminium.layer, ref.plastic.layer)
    g_ratio = loss_conductance_per_area(*ref_stack) / loss_conductance_per_area(*stack)
    c_ratio = heat_capacity_per_area(*stack) / heat_capacity_per_area(*ref_stack)
    p = preset.thermal
    assert p == derive_thermal_params(TABLE2, ref_stack, stack)
    assert p.c1_c_per_w == pytest.approx(TABLE2.c1_c_per_w * g_ratio)
    assert p.tau_s == pytest.approx(TABLE2.tau_s * c_ratio * g_ratio)
    assert p.c3_c_min2_per_mm2 == pytest.approx(TABLE2.c3_c_min2_per_mm2 * c_ratio * g_ratio)
    assert (p.c2_c_min_per_mm, p.c4) == (TABLE2.c2_c_min_per_mm, TABLE2.c4)


def test_derived_numbers_as_documented() -> None:
    pa6, pps = get_preset("pa6gf30_6082").thermal, get_preset("ppscf_2024").thermal
    assert pa6.c1_c_per_w == pytest.approx(0.2442, abs=5e-4)
    assert pa6.tau_s == pytest.approx(9.97, abs=0.01)
    assert pps.c1_c_per_w == pytest.approx(0.3762, abs=5e-4)
    assert pps.tau_s == pytest.approx(10.73, abs=0.01)
    # section 6.2: thinner sheet, less thermal mass -> heats faster for the same power
    assert pps.c1_c_per_w / pps.tau_s > 1.3 * TABLE2.c1_c_per_w / TABLE2.tau_s
    # ... and the PPS-CF conducts worse (section 6.2): it loses less, the steady gain is higher
    assert pps.c1_c_per_w > 1.4 * TABLE2.c1_c_per_w


def _slab_mean_conductance_fd(plastic_layer: object, contact_time_s: float) -> float:
    """Independent reference: implicit finite differences of the slab, face hot, back cold.

    The mean conductance is the heat that entered the face over the contact time (stored in
    the slab plus what left through the back) per kelvin, area and second.
    """
    lam = plastic_layer.conductivity_w_m_k  # type: ignore[attr-defined]
    alpha = plastic_layer.diffusivity_m2_s  # type: ignore[attr-defined]
    length = plastic_layer.thickness_mm * 1e-3  # type: ignore[attr-defined]
    cells, steps = 400, 4000
    dx, dt = length / cells, contact_time_s / steps
    r = alpha * dt / dx**2
    n = cells - 1  # interior nodes; the face is 1, the back 0
    matrix = np.diag(np.full(n, 1 + 2 * r)) - np.diag(np.full(n - 1, r), 1)
    matrix -= np.diag(np.full(n - 1, r), -1)
    inverse = np.linalg.inv(matrix)
    temp, out = np.zeros(n), 0.0
    for _ in range(steps):
        rhs = temp.copy()
        rhs[0] += r  # the face at 1 K
        temp = inverse @ rhs
        out += lam * temp[-1] / dx * dt
    stored = lam / alpha * np.trapezoid(np.concatenate(([1.0], temp, [0.0])), dx=dx)
    return float((stored + out) / contact_time_s)


@pytest.mark.parametrize("name", ["pehd_6082", "ppscf_2024"])
def test_plastic_conductance_is_the_slab_solution(name: str) -> None:
    layer = get_preset(name).plastic.layer
    fd = _slab_mean_conductance_fd(layer, TABLE2.tau_s)
    assert plastic_conductance_per_area(layer) == pytest.approx(fd, rel=5e-4)


def test_plastic_conductance_limits() -> None:
    layer = get_preset("pehd_6082").plastic.layer
    lam, alpha = layer.conductivity_w_m_k, layer.diffusivity_m2_s
    # thick sheet / short contact: the semi-infinite solid's mean 2 lambda / sqrt(pi alpha t)
    semi = 2 * lam / math.sqrt(math.pi * alpha * 1.0)
    assert plastic_conductance_per_area(layer, contact_time_s=1.0) == pytest.approx(semi, 1e-9)
    # thin sheet / long contact: steady conduction lambda / L
    thin = replace(layer, thickness_mm=0.1)
    steady = lam / 1e-4
    assert plastic_conductance_per_area(thin, contact_time_s=100.0) == pytest.approx(
        steady, rel=1e-3
    )
    assert plastic_conductance_per_area(thin, contact_time_s=100.0) > steady
    with pytest.raises(ConfigError, match="contact time must be positive"):
        plastic_conductance_per_area(layer, contact_time_s=0.0)


def test_temperature_setpoint_ranges() -> None:
    pehd = get_preset("pehd_6082")
    assert pehd.temperature_setpoint_allowed(240.0)
    assert not pehd.temperature_setpoint_allowed(22.0)
    assert not pehd.temperature_setpoint_allowed(301.0)
    assert get_preset("ppscf_2024").temperature_setpoint_allowed(340.0)
    for preset in PRESETS.values():
        assert preset.temperature_setpoint_allowed(preset.default_temperature_setpoint_c)
        assert preset.plastic.melting_temperature_c < preset.plastic.decomposition_temperature_c


def test_torque_calibrated_at_fig6_operating_point() -> None:
    pehd = get_preset("pehd_6082")
    s = softening_factor(240.0, pehd.aluminium, pehd.mechanics)
    torque = friction_torque_nm(2000.0, pehd.mechanics.friction_coefficient_cold * s)
    assert float(torque) == pytest.approx(25.0, rel=1e-9)


def test_softening_falls_with_temperature_and_faster_on_2024() -> None:
    pehd, pps = get_preset("pehd_6082"), get_preset("ppscf_2024")
    temps = [22.0, 150.0, 240.0, 350.0, 450.0]
    s = softening_factor(temps, pehd.aluminium, pehd.mechanics)
    assert s[0] == 1.0
    assert all(b < a for a, b in itertools.pairwise(s))
    assert softening_factor(400.0, pps.aluminium, pps.mechanics) < softening_factor(
        400.0, pehd.aluminium, pehd.mechanics
    )
