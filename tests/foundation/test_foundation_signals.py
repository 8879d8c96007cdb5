"""The one revolution average (fpj_common.signals) and the tools that use it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fpj_common.signals import revolution_average
from fpj_studies.identify_force import revolution_average as tick_average
from fpj_studies.identify_force import revolution_mean_force_n

# 600 1/min: one revolution = 0.1 s = 100 samples at 1 kHz; run-out +-50 N around 2000 N
T = np.arange(2000) * 1e-3
RUNOUT = 2000.0 + 50.0 * np.sin(2.0 * math.pi * 10.0 * T)


@pytest.mark.parametrize("trailing", [False, True])
def test_one_revolution_cancels_the_runout(trailing: bool) -> None:
    got = revolution_average(T, RUNOUT, 600.0, trailing=trailing)
    np.testing.assert_allclose(got[100:1900], 2000.0, atol=1e-9)


def test_trailing_window_is_exactly_one_revolution_ending_at_the_sample() -> None:
    ramp = np.arange(T.size, dtype=float)
    got = revolution_average(T, ramp, 600.0, trailing=True)
    # samples k-99..k: mean k - 49.5 (no off-by-one from rounding at the window's edge)
    np.testing.assert_allclose(got[99:], ramp[99:] - 49.5, atol=1e-9)
    np.testing.assert_allclose(got[:99], ramp[:99] / 2.0, atol=1e-9)  # the start: what exists


def test_non_finite_samples_are_left_out_not_counted_as_zero() -> None:
    level = np.full(T.size, 2000.0)
    level[[500, 501, 1200]] = [math.nan, math.inf, -math.inf]
    for trailing in (False, True):
        got = revolution_average(T, level, 600.0, trailing=trailing)
        np.testing.assert_array_equal(got, 2000.0)  # as zero it would read 1980 N
    assert np.all(np.isnan(revolution_average(T, np.full(T.size, math.nan), 600.0)))


def test_speed_must_be_finite_and_positive() -> None:
    speed = np.full(T.size, 600.0)
    speed[:10] = 0.0
    speed[10] = math.nan
    got = revolution_average(T, RUNOUT, speed)
    assert np.all(np.isnan(got[:11])) and np.all(np.isfinite(got[11:]))
    with pytest.raises(ValueError, match="one length"):
        revolution_average(T, RUNOUT[:-1], 600.0)


def test_force_identification_averages_ignore_nan_samples() -> None:
    """The per-tick revolution mean of the force identification (it counted NaN as 0 N)."""
    ticks, per_tick = 100, 20  # 0.02 s ticks of 20 samples, 600 1/min: 5 ticks per revolution
    samples = np.full((ticks, per_tick), 2000.0)
    samples[40, 3] = math.nan
    samples[41, :] = math.nan  # a whole tick lost
    trace = SimpleNamespace(
        force_samples_n=samples,
        time_s=0.02 * np.arange(1, ticks + 1),
        speed_rpm=np.full(ticks, 600.0),
    )
    got = revolution_mean_force_n(trace)  # type: ignore[arg-type]
    np.testing.assert_array_equal(got, 2000.0)
    trace.speed_rpm[:3] = 0.0
    assert np.all(np.isnan(revolution_mean_force_n(trace)[:3]))  # type: ignore[arg-type]


def test_tick_average_is_the_trailing_mean_over_whole_ticks() -> None:
    values = np.random.default_rng(3).normal(size=50)
    np.testing.assert_allclose(
        tick_average(values, 7), np.convolve(values, np.full(7, 1.0 / 7.0), "valid"), atol=1e-12
    )
