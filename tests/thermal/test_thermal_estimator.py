"""Online estimator: follows the material under the tool, gaps / NaN, feed-rate changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpj_thermal.core import materials as mat
from fpj_thermal.core.estimator import EstimatorConfig, ToolPassEstimator
from fpj_thermal.core.tool_pass import ToolPassModel, tool_pass_time_s
from fpj_thermal.errors import EstimatorError

PERIOD = 1.0 / 220.0


@pytest.fixture(scope="module")
def pass_model() -> ToolPassModel:
    return ToolPassModel(mat.preset_stack("pehd_6082"))


def drive(est, t_end, feed, tf, *, start=0.0, x0=0.0, nan_from=None, gap=None):
    """Feed 220 Hz samples (tf(t)) and 10 Hz updates; returns the states and final x."""
    states, x = [], x0
    k0 = round(start / PERIOD)
    t = start
    while t < t_end - 1e-9:
        t_next = round(t + 0.1, 10)
        k1 = int(t_next / PERIOD)
        times = np.arange(k0, k1) * PERIOD
        vals = np.array([tf(s) for s in times])
        if nan_from is not None:
            vals[times >= nan_from] = math.nan
        if gap is not None:
            keep = (times < gap[0]) | (times >= gap[1])
            times, vals = times[keep], vals[keep]
        if times.size:
            est.add_samples(float(times[0]), PERIOD, vals) if gap is None else [
                est.add_samples(float(s), PERIOD, [v]) for s, v in zip(times, vals, strict=True)
            ]
        k0 = k1
        x += feed(t) / 60.0 * (t_next - t)
        states.append(est.update(t_next, x, feed(t_next)))
        t = t_next
    return states, x


def test_constant_tf_reproduces_the_tool_pass(pass_model: ToolPassModel) -> None:
    est = ToolPassEstimator(pass_model)
    est.update(0.0, 0.0, 450.0)
    states, _ = drive(est, 4.5, lambda t: 450.0, lambda t: 240.0)
    assert not states[0].valid and "first pass not complete" in states[0].flag
    done = [s for s in states if s.pass_complete]
    assert done and all(s.valid for s in done)
    ref = pass_model.run_feed_rate(240.0, 450.0)
    s = done[-1]
    assert s.joining_temperature_c == pytest.approx(ref.joining_temperature_c[0], abs=0.02)
    assert s.melt_layer_thickness_mm == pytest.approx(ref.melt_layer_thickness_mm[0], abs=0.002)
    np.testing.assert_allclose(s.peak_temperature_c, ref.peak_temperature_c[0], atol=0.1)
    assert s.tool_pass_time_s == pytest.approx(tool_pass_time_s(450.0))
    assert 32 <= s.columns <= 35  # t_sim / 0.1 s material points in the footprint


def test_nan_and_gaps_hold_and_flag_then_recover(pass_model: ToolPassModel) -> None:
    est = ToolPassEstimator(pass_model)
    est.update(0.0, 0.0, 450.0)
    states, x = drive(est, 4.0, lambda t: 450.0, lambda t: 240.0)
    assert states[-1].valid
    states, x = drive(est, 5.0, lambda t: 450.0, lambda t: 240.0, start=4.0, x0=x, nan_from=4.0)
    bad = [s for s in states if not s.valid]
    assert bad and "T_F missing" in bad[-1].flag and "240.0" in bad[-1].flag
    assert est.samples_invalid > 200
    # the held value keeps the estimate finite and near the truth
    assert bad[-1].joining_temperature_c == pytest.approx(states[0].joining_temperature_c, abs=0.5)
    states, _ = drive(est, 6.0, lambda t: 450.0, lambda t: 240.0, start=5.0, x0=x)
    assert states[-1].valid and states[-1].flag == ""


def test_a_corrupted_tms_sample_is_dropped_not_taken_as_t_f(pass_model: ToolPassModel) -> None:
    """A sample no thermocouple can read (1e6 degC) counts as invalid; T_J does not move."""
    clean, glitched = ToolPassEstimator(pass_model), ToolPassEstimator(pass_model)
    for est in (clean, glitched):
        est.update(0.0, 0.0, 450.0)
    states_clean, _ = drive(clean, 4.5, lambda t: 450.0, lambda t: 240.0)
    glitched.add_samples(0.5, PERIOD, [1e6, -1e4, 240.0])
    states_glitched, _ = drive(glitched, 4.5, lambda t: 450.0, lambda t: 240.0)
    assert glitched.samples_invalid == clean.samples_invalid + 2
    assert states_glitched[-1].valid
    assert states_glitched[-1].joining_temperature_c == pytest.approx(
        states_clean[-1].joining_temperature_c, abs=1e-6
    )


def test_feed_rate_change_adapts_the_pass_time(pass_model: ToolPassModel) -> None:
    est = ToolPassEstimator(pass_model)
    est.update(0.0, 0.0, 750.0)

    def feed(t: float) -> float:
        return 750.0 if t < 2.0 else 300.0

    states, _ = drive(est, 2.0 + tool_pass_time_s(300.0) + 2.5, feed, lambda t: 250.0)
    slow = pass_model.run_feed_rate(250.0, 300.0)
    fast = pass_model.run_feed_rate(250.0, 750.0)
    last = states[-1]
    assert last.valid and last.tool_pass_time_s == pytest.approx(5.0)
    assert last.melt_layer_thickness_mm == pytest.approx(
        slow.melt_layer_thickness_mm[0], abs=0.003
    )
    assert slow.melt_layer_thickness_mm[0] > fast.melt_layer_thickness_mm[0] + 0.1


def test_no_samples_and_bad_inputs(pass_model: ToolPassModel) -> None:
    est = ToolPassEstimator(pass_model)
    s = est.update(0.0, 0.0, 450.0)
    assert not s.valid and "no valid T_F" in s.flag and math.isnan(s.joining_temperature_c)
    with pytest.raises(EstimatorError):
        est.add_samples(0.0, 0.0, [240.0])
    with pytest.raises(EstimatorError):
        est.update(math.nan, 0.0, 450.0)
    with pytest.raises(EstimatorError, match="substeps"):
        EstimatorConfig(substeps=0)
