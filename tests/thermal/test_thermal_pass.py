"""Tool pass: eq. (29), melt-layer thickness (Fig. 8 range), accuracy vs a fine reference."""

from __future__ import annotations

import numpy as np
import pytest

from fpj_thermal.core import materials as mat
from fpj_thermal.core.fdm import ColumnModel
from fpj_thermal.core.tool_pass import (
    ToolPassModel,
    graded_steps_s,
    melt_layer_thickness_mm,
    tool_pass_time_s,
)
from fpj_thermal.errors import GridError


def test_tool_pass_time_eq_29() -> None:
    assert tool_pass_time_s(450.0) == pytest.approx(25.0 / 7.5)
    assert tool_pass_time_s(150.0, tool_diameter_mm=20.0) == pytest.approx(8.0)
    with pytest.raises(GridError, match="feed rate"):
        tool_pass_time_s(0.0)
    steps = graded_steps_s(3.3, first_step_s=1e-3, growth=1.5, max_step_s=0.1)
    assert steps.sum() == pytest.approx(3.3) and steps[0] == 1e-3 and steps.max() <= 0.1


def test_pehd_6082_melt_layer_in_fig8_range_growing_with_tf_falling_with_v() -> None:
    pm = ToolPassModel(mat.preset_stack("pehd_6082"))
    t_f = np.array([220.0, 240.0, 260.0])
    melt = np.array([pm.run_feed_rate(t_f, v).melt_layer_thickness_mm for v in (150, 450, 750)])
    assert np.all((melt >= 0.3) & (melt <= 1.5)), melt
    assert np.all(np.diff(melt, axis=1) > 0.0)  # grows with T_F
    assert np.all(np.diff(melt, axis=0) < 0.0)  # falls with v


def test_pass_is_within_0p1_k_of_a_fine_reference() -> None:
    stack = mat.preset_stack("pehd_6082")
    t_f = np.array([220.0, 260.0])
    res = ToolPassModel(stack).run_feed_rate(t_f, 450.0)
    ref = ToolPassModel(stack, first_step_s=1e-4, growth=1.05, max_step_s=2e-3).run_feed_rate(
        t_f, 450.0
    )
    np.testing.assert_allclose(res.joining_temperature_c, ref.joining_temperature_c, atol=0.1)
    # the peak profile inside the plastic carries the time error of the melting front
    # (max 0.1 s steps): measured 0.17 K; the surface cells are monotone (no overshoot)
    np.testing.assert_allclose(res.peak_temperature_c, ref.peak_temperature_c, atol=0.25)
    assert np.all(res.peak_temperature_c <= t_f[:, None] + 1e-9)
    np.testing.assert_allclose(
        res.melt_layer_thickness_mm, ref.melt_layer_thickness_mm, atol=0.005
    )
    # T_J is close to T_F (thin, highly conductive aluminium) but below it
    assert np.all(res.joining_temperature_c < t_f) and np.all(res.joining_temperature_c > t_f - 3)


def test_contact_resistance_and_latent_heat_lower_the_melt_layer() -> None:
    base = ToolPassModel(mat.preset_stack("pehd_6082")).run_feed_rate(240.0, 450.0)
    resist = ToolPassModel(
        mat.preset_stack("pehd_6082", contact_resistance_m2k_w=1e-3)
    ).run_feed_rate(240.0, 450.0)
    no_latent = ToolPassModel(mat.preset_stack("pehd_6082", latent_heat=False)).run_feed_rate(
        240.0, 450.0
    )
    assert resist.joining_temperature_c[0] < base.joining_temperature_c[0] - 1.0
    assert resist.melt_layer_thickness_mm[0] < base.melt_layer_thickness_mm[0]
    assert no_latent.melt_layer_thickness_mm[0] > base.melt_layer_thickness_mm[0] + 0.02


@pytest.mark.parametrize("preset", ["pa6gf30_6082", "ppscf_2024"])
def test_other_presets_melt_at_the_paper_set_points(preset: str) -> None:
    t_f = {"pa6gf30_6082": 275.0, "ppscf_2024": 320.0}[preset]
    res = ToolPassModel(mat.preset_stack(preset)).run_feed_rate(t_f, 400.0)
    assert 0.05 < res.melt_layer_thickness_mm[0] < 1.5


def test_melt_layer_thickness_interpolates_the_peak_profile() -> None:
    model = ColumnModel(mat.preset_stack("pehd_6082", cells_per_layer=10))
    sl = model.plastic_cells
    depth = model.depth_mm[sl] - model.joint_depth_mm  # 0.25, 0.75, ... mm
    peak = np.full((3, model.n_cells), 22.0)
    peak[0, sl] = 233.0 - 100.0 * depth  # crosses T_m = 133 at 1.0 mm
    peak[2, sl] = 300.0
    melt = melt_layer_thickness_mm(model, peak, np.array([233.0, 120.0, 300.0]))
    np.testing.assert_allclose(melt, [1.0, 0.0, 5.0])
