"""Issue 16 on the machine core: Table 4 at 240 °C, both profiles, on the physical plant.

The campaign through the ROS graph (``fpj-campaign``, docs/campaign.md) takes minutes; these
four rows of it run on the pure machine core in ~25 s (seed 0, 200 mm, the campaign's start
speeds, each profile's start sequence) and check the shape the acceptance asks for: the
paper's controller spreads T_F more as the feed rate rises and falls short of T_set at
750 mm/min, as the paper's measurements do, its σ_TF lands near the paper's, and our profile
beats it on every row.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fpj_common.materials import get_combination
from fpj_common.phases import WeldPhase
from fpj_control.core.force_controller import ForceController
from fpj_control.core.profiles import start_sequence, temperature_config
from fpj_control.core.temperature_controller import TemperatureController
from fpj_control.core.temperature_model import (
    TABLE2_PEHD_6082,
    default_model_path,
    load_temperature_model,
)
from fpj_sim.core.config import MachineConfig
from fpj_studies.campaign import CampaignRow, campaign_rows, sigma_tf_factor
from fpj_studies.identify_force import WeldTrace, mpc_force_law, run_weld

pytestmark = pytest.mark.slow

SETPOINT_C = 240.0
FEED_RATES_MM_MIN = (150.0, 450.0, 600.0, 750.0)
#: the stationary window of the campaign, mm of seam (60 mm to end − 10 mm)
WINDOW_MM = (60.0, 190.0)


def _row(feed_rate_mm_min: float) -> CampaignRow:
    (row,) = (
        r
        for r in campaign_rows(("4",))
        if r.feed_rate_mm_min == feed_rate_mm_min and r.temperature_setpoint_c == SETPOINT_C
    )
    return row


def _weld(row: CampaignRow, profile: str) -> WeldTrace:
    model = (
        TABLE2_PEHD_6082
        if profile == "paper"
        else load_temperature_model(default_model_path(slow_mode=True))
    )
    job = row.job(seam_length_mm=200.0, seed=0)
    controller = TemperatureController(temperature_config(profile, model=model))
    base = MachineConfig()
    band_k = start_sequence(profile).feed_start_band_k  # the profile's start, as the graph's
    config = replace(base, cycle=replace(base.cycle, feed_start_band_k=band_k))
    return run_weld(
        job, mpc_force_law(ForceController()), temperature_controller=controller, config=config
    )


def _window_error(trace: WeldTrace) -> np.ndarray:
    x = trace.seam_position_mm
    inside = (x >= WINDOW_MM[0]) & (x <= WINDOW_MM[1])
    return trace.temperature_c[inside] - SETPOINT_C


@pytest.fixture(scope="module")
def welds() -> dict[tuple[float, str], WeldTrace]:
    return {(v, p): _weld(_row(v), p) for v in FEED_RATES_MM_MIN for p in ("paper", "fpj")}


def test_every_weld_is_done_below_the_limit(welds: dict[tuple[float, str], WeldTrace]) -> None:
    limit_c = get_combination("pehd_6082").tool_temperature_limit_c
    for key, trace in welds.items():
        assert trace.final_phase == WeldPhase.DONE, key
        assert float(np.max(trace.temperature_c)) <= limit_c, key


def test_the_paper_profile_spreads_more_with_the_feed_rate_as_measured(
    welds: dict[tuple[float, str], WeldTrace],
) -> None:
    """σ_TF rises with v; log-RMS of simulated / measured σ_TF within the ×1.5 of Table 4."""
    sigmas = [float(_window_error(welds[v, "paper"]).std()) for v in FEED_RATES_MM_MIN]
    assert sigmas == sorted(sigmas) and sigmas[-1] > 4.0 * sigmas[0]
    measured = [_row(v).paper_tool_temperature_std_c for v in FEED_RATES_MM_MIN]
    logs = [math.log(s / m) for s, m in zip(sigmas, measured, strict=True)]
    assert math.sqrt(sum(x * x for x in logs) / len(logs)) < math.log(sigma_tf_factor("4"))


def test_the_paper_profile_is_still_settling_at_750_mm_min(
    welds: dict[tuple[float, str], WeldTrace],
) -> None:
    """T̄_F short of T_set at 750 mm/min (the paper: 234.1 °C at 240 °C), not at 150."""
    assert float(_window_error(welds[750.0, "paper"]).mean()) < -2.0
    assert abs(float(_window_error(welds[150.0, "paper"]).mean())) < 1.0


def test_our_profile_beats_the_paper_profile_on_every_row(
    welds: dict[tuple[float, str], WeldTrace],
) -> None:
    for v in FEED_RATES_MM_MIN:
        ours, paper = _window_error(welds[v, "fpj"]), _window_error(welds[v, "paper"])
        assert abs(ours.mean()) <= 2.0, v
        assert abs(ours.mean()) < abs(paper.mean()), v
        assert ours.std() < paper.std(), v


def _at_feed_c(trace: WeldTrace) -> float:
    return float(trace.temperature_c[np.argmax(trace.seam_position_mm > 0.0)])


def test_our_start_sequence_feeds_near_the_setpoint(
    welds: dict[tuple[float, str], WeldTrace],
) -> None:
    """Ours feeds once T_F is near T_set (the gated start); the paper's start feeds a cold tool."""
    threshold_c = SETPOINT_C - start_sequence("fpj").feed_start_band_k
    assert start_sequence("paper").feed_start_band_k == 0.0
    for v in FEED_RATES_MM_MIN:
        assert threshold_c - 2.0 <= _at_feed_c(welds[v, "fpj"]) <= threshold_c + 10.0, v
        assert _at_feed_c(welds[v, "paper"]) < threshold_c - 50.0, v
