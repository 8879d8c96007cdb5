"""fpj's temperature MPC with the slow mode on the physical machine core (docs/control.md).

The plant's surroundings warm more slowly than eq. (7)'s single time constant, so the MPC
with the Table 2 model settles 0.5-0.75 K above T_set at 450-600 mm/min without the seam
disturbances (``python scripts/compare_slow_mode.py``); with the slow mode identified on the
machine (the shipped model file) it does not.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from fpj_common.jobs import WeldJobSpec
from fpj_control.core.force_controller import ForceController
from fpj_control.core.profiles import temperature_config
from fpj_control.core.temperature_controller import (
    TemperatureController,
    TemperatureControllerConfig,
)
from fpj_control.core.temperature_model import (
    TABLE2_PEHD_6082,
    default_model_path,
    load_temperature_model,
)
from fpj_control.errors import ControllerConfigError
from fpj_sim.core.config import MachineConfig
from fpj_studies.identify_force import mpc_force_law, run_weld

SLOW_MODE = load_temperature_model(default_model_path(slow_mode=True))


@functools.cache
def _weld(slow_mode: bool, feed_rate_mm_min: float, disturbance_scale: float):
    model = SLOW_MODE if slow_mode else TABLE2_PEHD_6082
    config = TemperatureControllerConfig(model=model)  # the fpj profile's defaults
    trace = run_weld(
        WeldJobSpec(
            material="pehd_6082",
            feed_rate_mm_min=feed_rate_mm_min,
            temperature_setpoint_c=240.0,
            seam_length_mm=200.0,
            seed=0,
        ),
        mpc_force_law(ForceController()),
        temperature_controller=TemperatureController(config),
        config=MachineConfig(disturbance_scale=disturbance_scale),
    )
    window = (trace.seam_position_mm >= 60.0) & (trace.seam_position_mm <= 190.0)
    error = trace.temperature_c[window] - 240.0
    return trace, float(error.mean()), float(error.std())


@pytest.mark.slow  # four welds on the machine core, ~10 s
@pytest.mark.parametrize(
    ("feed_rate_mm_min", "eq7_offset_min_k"),
    # measured +0.75 / +0.46 K (compare_slow_mode.py); on the plant before the steeper
    # friction law both were +0.71 K and the bound 0.5 K at both
    [(450.0, 0.5), (600.0, 0.35)],
)
def test_the_slow_mode_removes_the_offset_eq7_leaves(
    feed_rate_mm_min: float, eq7_offset_min_k: float
) -> None:
    _, eq7_mean, _ = _weld(False, feed_rate_mm_min, 0.0)
    trace, mean, _ = _weld(True, feed_rate_mm_min, 0.0)
    # the limitation: the first-order model lets T_F settle from above
    assert eq7_mean > eq7_offset_min_k
    assert abs(mean) < 0.2
    assert abs(mean) < 0.25 * eq7_mean  # the slow mode removes at least three quarters of it
    assert trace.final_phase.name == "DONE"


@pytest.mark.slow
def test_the_slow_mode_tracks_the_seam_disturbances_closer_without_overshoot() -> None:
    _, eq7_mean, eq7_std = _weld(False, 450.0, 1.0)
    trace, mean, std = _weld(True, 450.0, 1.0)
    assert abs(mean) < abs(eq7_mean) and std < eq7_std
    # the approach from the cold start: no more than the first-order model's overshoot
    eq7_trace, _, _ = _weld(False, 450.0, 1.0)
    assert np.max(trace.temperature_c) <= np.max(eq7_trace.temperature_c) + 1.0
    assert np.max(trace.temperature_c) < 240.0 + 6.0


def test_the_controller_estimates_the_slow_store_and_approaches_by_the_model() -> None:
    ctl = TemperatureController(TemperatureControllerConfig(model=SLOW_MODE))
    n_delay = 2  # 0.128 s at 0.1 s
    assert ctl.mpc.config.n_states == 3 + n_delay
    assert ctl.config.approach_time_constant_s == 1.0
    assert TemperatureControllerConfig().approach_time_constant_s == 0.0  # eq. (7)
    chosen = TemperatureControllerConfig(model=SLOW_MODE, reference_time_constant_s=0.0)
    assert chosen.approach_time_constant_s == 0.0
    with pytest.raises(ControllerConfigError, match="reference_time_constant_s must be >= 0"):
        TemperatureControllerConfig(reference_time_constant_s=-1.0)


def test_the_paper_profile_refuses_a_model_with_the_slow_mode() -> None:
    with pytest.raises(ControllerConfigError, match=r"paper profile.s model is eq. \(7\)"):
        temperature_config("paper", model=SLOW_MODE)
    assert temperature_config("fpj", model=SLOW_MODE).model.has_slow_mode
