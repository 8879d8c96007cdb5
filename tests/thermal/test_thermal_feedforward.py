"""Feed-forward (C4): invert the monotone pass map to a T_F set-point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpj_thermal.core import materials as mat
from fpj_thermal.core.feedforward import FeedForward, FeedForwardConfig
from fpj_thermal.core.tool_pass import ToolPassModel
from fpj_thermal.errors import FeedForwardError, TargetUnreachableError


@pytest.fixture(scope="module")
def ff() -> FeedForward:
    return FeedForward(ToolPassModel(mat.preset_stack("pehd_6082")))


@pytest.mark.parametrize(("target", "feed"), [(200.0, 450.0), (245.0, 200.0), (170.0, 700.0)])
def test_joining_temperature_target_is_reproduced(
    ff: FeedForward, target: float, feed: float
) -> None:
    t_f = ff.setpoint_for_joining_temperature(target, feed)
    lo, hi = ff.tool_temperature_range_c
    assert lo <= t_f <= hi and t_f > target
    back = ff.pass_model.run_feed_rate(t_f, feed).joining_temperature_c[0]
    assert abs(back - target) <= 0.01 * target


@pytest.mark.parametrize(("target", "feed"), [(0.4, 450.0), (0.9, 150.0)])
def test_melt_depth_target_is_reproduced(ff: FeedForward, target: float, feed: float) -> None:
    t_f = ff.setpoint_for_melt_depth(target, feed)
    back = ff.pass_model.run_feed_rate(t_f, feed).melt_layer_thickness_mm[0]
    assert abs(back - target) <= 0.01 * target


def test_setpoint_grows_with_feed_rate(ff: FeedForward) -> None:
    sp = [ff.setpoint_for_melt_depth(0.45, v) for v in (300.0, 450.0, 600.0)]
    assert np.all(np.diff(sp) > 0.0)


def test_impossible_targets_are_rejected_with_a_reason(ff: FeedForward) -> None:
    with pytest.raises(TargetUnreachableError, match="above the reachable range"):
        ff.setpoint_for_joining_temperature(400.0, 450.0)
    with pytest.raises(TargetUnreachableError, match="below the reachable range"):
        ff.setpoint_for_joining_temperature(100.0, 450.0)
    with pytest.raises(TargetUnreachableError, match="above"):
        ff.setpoint_for_melt_depth(4.0, 750.0)
    with pytest.raises(FeedForwardError, match="> 0"):
        ff.setpoint_for_melt_depth(0.0, 450.0)
    with pytest.raises(FeedForwardError, match="feed rate"):
        ff.setpoint_for_joining_temperature(200.0, math.nan)
    with pytest.raises(FeedForwardError):
        FeedForwardConfig(tool_temperature_range_c=(300.0, 200.0))
    assert issubclass(TargetUnreachableError, ValueError)
