"""Material data, presets and layer stacks of fpj_thermal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from fpj_thermal.core import materials as mat
from fpj_thermal.errors import MaterialError, ThermalError


def test_eurocode_aluminium_values_at_20c() -> None:
    assert mat.EN_AW_6082_T6.conductivity(20.0) == pytest.approx(0.07 * 20 + 190)
    assert mat.EN_AW_2024_T3.conductivity(20.0) == pytest.approx(0.1 * 20 + 140)
    assert mat.EN_AW_6082_T6.specific_heat(20.0) == pytest.approx(0.41 * 20 + 903)
    assert mat.EN_AW_6082_T6.density(20.0) == pytest.approx(2700.0)
    assert mat.EN_AW_2024_T3.density(20.0) == pytest.approx(2770.0)
    # thermal expansion makes the alloy lighter when hot
    assert mat.EN_AW_6082_T6.density(400.0) < 0.98 * 2700.0


def test_steel_is_constant_eq_26_to_28() -> None:
    t = np.array([22.0, 300.0, 700.0])
    np.testing.assert_allclose(mat.STEEL.density(t), 7850.0)
    np.testing.assert_allclose(mat.STEEL.specific_heat(t), 486.0)
    np.testing.assert_allclose(mat.STEEL.conductivity(t), 49.8)
    assert mat.STEEL.diffusivity(100.0) == pytest.approx(49.8 / (7850.0 * 486.0))


@pytest.mark.parametrize("plastic", [mat.PE_HD, mat.PA6_GF30, mat.PPS_CF])
def test_latent_heat_peak_integrates_to_the_melting_enthalpy(plastic: mat.Material) -> None:
    melting = plastic.melting
    assert melting is not None
    t_m, w = melting.temperature_c, melting.width_k
    extra, _ = quad(
        lambda t: plastic.specific_heat(t) - plastic.specific_heat(t, latent_heat=False),
        t_m - 10 * w,
        t_m + 10 * w,
        points=[t_m],
    )
    assert extra == pytest.approx(melting.latent_heat_j_kg, rel=1e-6)
    lo, _hi = plastic.tool_temperature_range_c
    assert lo > t_m


def test_presets_have_the_machine_names_and_thicknesses() -> None:
    assert set(mat.PRESETS) == {"pehd_6082", "pa6gf30_6082", "ppscf_2024"}
    stack = mat.preset_stack("ppscf_2024")
    assert [layer.thickness_mm for layer in stack.layers] == [2.0, 2.17, 20.0]
    assert [layer.cells for layer in stack.layers] == [50, 50, 50]
    assert stack.plastic is mat.PPS_CF
    assert stack.joint_depth_mm == pytest.approx(2.0)
    assert stack.initial_temperature_c == 22.0
    assert stack.contact_resistance_m2k_w == ()


def test_invalid_inputs_raise_the_package_error() -> None:
    with pytest.raises(MaterialError, match="unknown material preset"):
        mat.preset_stack("pvc_1050")
    with pytest.raises(MaterialError, match="contact resistances"):
        mat.preset_stack("pehd_6082", contact_resistance_m2k_w=-1e-4)
    with pytest.raises(MaterialError, match="increasing"):
        mat.Material("x", (10.0, 5.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), source="test")
    with pytest.raises(MaterialError, match="cells"):
        mat.Layer(mat.STEEL, 1.0, 0)
    with pytest.raises(ThermalError):
        mat.Melting(130.0, 1e5, 0.1, source="test")
    assert issubclass(MaterialError, ValueError)
