"""Online T_J estimator: follows the material points under the tool (pure, no rclpy).

At every update (10 Hz) a new material point enters the tool footprint at the current seam
position. Every point inside the footprint is a column of the FDM model and is advanced,
all columns in one batched solve, with the measured T_F history of the interval (linear
interpolation of the valid samples). A point leaves when the tool has moved d_tool past its
entry position; its exit time is interpolated inside the interval, so its pass lasts t_sim =
d_tool / v (eq. (29)) at constant v and adapts to feed-rate changes. The estimate is the
result of the point that left last.

Missing T_F (no valid sample for ``stale_after_s``: gaps, NaN samples) is bridged by holding
the last valid value, and the estimate is flagged invalid while that lasts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fpj_common.signals import plausible_temperature
from fpj_thermal.core.fdm import STAGE_FRACTIONS
from fpj_thermal.core.tool_pass import (
    TOOL_DIAMETER_MM,
    ToolPassModel,
    melt_layer_thickness_mm,
    tool_pass_time_s,
)
from fpj_thermal.errors import EstimatorError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of the online estimator.

    Attributes:
        tool_diameter_mm: d_tool, mm (eq. (29)).
        substeps: TR-BDF2 steps per update for every column after its first interval.
        entry_substeps: implicit Euler steps of a column's first interval (entry).
        entry_growth: ratio between consecutive entry steps (graded steps resolve the jump
            of T_F when a point enters the footprint).
        stale_after_s: T_F is "missing" when the newest valid sample is older than this, s.
        sample_horizon_s: how long valid samples are kept, s.
        min_spacing_mm: a new point enters only when the tool moved at least this far, mm.
        max_columns: most material points followed at once (the oldest is dropped beyond).
    """

    tool_diameter_mm: float = TOOL_DIAMETER_MM
    substeps: int = 1
    entry_substeps: int = 6
    entry_growth: float = 2.0
    stale_after_s: float = 0.25
    sample_horizon_s: float = 2.0
    min_spacing_mm: float = 0.01
    max_columns: int = 400

    def __post_init__(self) -> None:
        """Validate."""
        checks = (
            (
                math.isfinite(self.tool_diameter_mm) and self.tool_diameter_mm > 0.0,
                "tool_diameter_mm > 0",
            ),
            (isinstance(self.substeps, int) and 1 <= self.substeps <= 50, "substeps in [1, 50]"),
            (
                isinstance(self.entry_substeps, int) and 1 <= self.entry_substeps <= 50,
                "entry_substeps in [1, 50]",
            ),
            (
                math.isfinite(self.entry_growth) and 1.0 <= self.entry_growth <= 20.0,
                "entry_growth in [1, 20]",
            ),
            (math.isfinite(self.stale_after_s) and self.stale_after_s > 0.0, "stale_after_s > 0"),
            (self.sample_horizon_s > self.stale_after_s, "sample_horizon_s > stale_after_s"),
            (
                math.isfinite(self.min_spacing_mm) and self.min_spacing_mm > 0.0,
                "min_spacing_mm > 0",
            ),
            (isinstance(self.max_columns, int) and self.max_columns >= 2, "max_columns >= 2"),
        )
        for ok, what in checks:
            if not ok:
                msg = f"invalid estimator config: need {what} ({self})"
                raise EstimatorError(msg)


@dataclass(frozen=True)
class ThermalState:
    """One estimate (what the node publishes as ThermalEstimate).

    Attributes:
        time_s: sim time of the estimate, s.
        valid: T_F was available and a full pass has been completed.
        flag: why not valid, empty when valid.
        tool_temperature_c: T_F used at the end of the interval (held if missing), degC.
        tool_pass_time_s: t_sim at the current feed rate, s (NaN when stopped).
        joining_temperature_c: T_J at the end of the pass of the last finished point, degC.
        peak_joining_temperature_c: its highest T_J during the pass, degC.
        melt_layer_thickness_mm: its melt-layer thickness, mm.
        depth_mm: cell centres, mm.
        peak_temperature_c: its peak temperature per cell, degC.
        pass_complete: a point has completed its pass (else the values are those of the
            oldest point so far, partway through its pass).
        columns: material points followed now.
    """

    time_s: float
    valid: bool
    flag: str
    tool_temperature_c: float
    tool_pass_time_s: float
    joining_temperature_c: float
    peak_joining_temperature_c: float
    melt_layer_thickness_mm: float
    depth_mm: FloatArray = field(repr=False)
    peak_temperature_c: FloatArray = field(repr=False)
    pass_complete: bool = False
    columns: int = 0


class ToolPassEstimator:
    """Follows the material points under the tool; call :meth:`add_samples` and :meth:`update`."""

    def __init__(
        self, pass_model: ToolPassModel, *, config: EstimatorConfig | None = None
    ) -> None:
        """Bind to a discretised stack.

        Args:
            pass_model: the stack, grid and solver.
            config: estimator settings.
        """
        self.pass_model = pass_model
        self.model = pass_model.model
        self.solver = pass_model.solver
        self.config = config or EstimatorConfig()
        self.reset()

    def reset(self) -> None:
        """Forget all samples and material points (a new weld)."""
        n = self.model.n_cells
        self._s_time = np.empty(0)
        self._s_value = np.empty(0)
        self._temp = np.empty((0, n))
        self._peak = np.empty((0, n))
        self._peak_j = np.empty(0)
        self._x_entry = np.empty(0)
        self._fresh = np.empty(0, dtype=bool)
        self._t_prev: float | None = None
        self._x_prev = 0.0
        self._last: tuple[float, float, float, FloatArray] | None = None
        self.samples_invalid = 0
        self.columns_dropped = 0

    def add_samples(self, first_time_s: float, period_s: float, values_c: ArrayLike) -> None:
        """Add a block of T_F samples; non-finite or implausible ones are counted and ignored.

        Implausible: outside what the thermocouple can read (``plausible_temperature``).
        """
        vals = np.asarray(values_c, dtype=float).ravel()
        if not (math.isfinite(first_time_s) and math.isfinite(period_s) and period_s > 0.0):
            msg = f"sample block needs finite time and period > 0, got {first_time_s}, {period_s}"
            raise EstimatorError(msg)
        times = first_time_s + period_s * np.arange(vals.size)
        ok = plausible_temperature(vals)
        self.samples_invalid += int(vals.size - ok.sum())
        if not ok.any():
            return
        t_new, v_new = times[ok], vals[ok]
        t_all = np.concatenate((self._s_time, t_new))
        v_all = np.concatenate((self._s_value, v_new))
        if t_new.size and self._s_time.size and t_new[0] <= self._s_time[-1]:
            order = np.argsort(t_all, kind="stable")
            t_all, v_all = t_all[order], v_all[order]
        keep = t_all >= t_all[-1] - self.config.sample_horizon_s
        self._s_time, self._s_value = t_all[keep], v_all[keep]

    def _surface(self, times_s: FloatArray) -> FloatArray:
        return np.interp(times_s, self._s_time, self._s_value)

    def _spawn(self, x_mm: float) -> None:
        if self._x_entry.size and x_mm - self._x_entry[-1] < self.config.min_spacing_mm:
            return
        if self._x_entry.size >= self.config.max_columns:
            self._keep(np.arange(self._x_entry.size) > 0)
            self.columns_dropped += 1
        n = self.model.n_cells
        t0 = self.model.stack.initial_temperature_c
        self._temp = np.vstack((self._temp, np.full((1, n), t0)))
        self._peak = np.vstack((self._peak, np.full((1, n), t0)))
        self._peak_j = np.append(self._peak_j, t0)
        self._x_entry = np.append(self._x_entry, x_mm)
        self._fresh = np.append(self._fresh, True)

    def _keep(self, mask: NDArray[np.bool_]) -> None:
        self._temp, self._peak = self._temp[mask], self._peak[mask]
        self._peak_j, self._x_entry = self._peak_j[mask], self._x_entry[mask]
        self._fresh = self._fresh[mask]

    def _advance(self, t_prev: float, dt_col: FloatArray) -> None:
        """Step every column with dt_col > 0 from t_prev by dt_col (sub-stepped).

        Columns in their first interval (``fresh``) take ``entry_substeps`` graded implicit
        Euler steps (monotone after the jump of T_F), the others ``substeps`` TR-BDF2 steps.
        """
        cfg = self.config
        for fresh in (False, True):
            sel = (dt_col > 0.0) & (self._fresh == fresh)
            if not sel.any():
                continue
            n_sub = cfg.entry_substeps if fresh else cfg.substeps
            w = cfg.entry_growth ** np.arange(n_sub) if fresh else np.ones(n_sub)
            w = w / w.sum()
            dt_a = dt_col[sel]
            temp, peak, peak_j = self._temp[sel], self._peak[sel], self._peak_j[sel]
            start = np.full(dt_a.size, t_prev)
            fr = np.asarray(STAGE_FRACTIONS)[:, None]
            for weight in w:
                h = dt_a * weight
                surf = self._surface(start + fr * h)
                temp, _ = self.solver.step(temp, h, surf, scheme="euler" if fresh else None)
                np.maximum(peak, temp, out=peak)
                np.maximum(peak_j, self.model.joint_temperature(temp), out=peak_j)
                start = start + h
            self._temp[sel], self._peak[sel], self._peak_j[sel] = temp, peak, peak_j
        self._fresh[:] = False

    def update(
        self, time_s: float, seam_position_mm: float, feed_rate_mm_min: float
    ) -> ThermalState:
        """Advance to ``time_s`` with the tool at ``seam_position_mm`` and return the estimate.

        Args:
            time_s: sim time, s (non-decreasing).
            seam_position_mm: tool position along the seam, mm.
            feed_rate_mm_min: current feed rate, mm/min (for t_sim in the estimate).
        """
        if not (math.isfinite(time_s) and math.isfinite(seam_position_mm)):
            msg = f"time and seam position must be finite, got {time_s}, {seam_position_mm}"
            raise EstimatorError(msg)
        have_tf = self._s_time.size > 0
        flags = []
        if not have_tf:
            flags.append("no valid T_F sample yet")
        elif time_s - self._s_time[-1] > self.config.stale_after_s:
            age = time_s - self._s_time[-1]
            flags.append(f"T_F missing for {age:.2f} s: held at {self._s_value[-1]:.1f} degC")
        if have_tf and self._t_prev is not None and time_s > self._t_prev:
            dt = time_s - self._t_prev
            dx = seam_position_mm - self._x_prev
            exit_x = self._x_entry + self.config.tool_diameter_mm
            leaving = seam_position_mm >= exit_x
            frac = np.ones_like(exit_x)
            if dx > 0.0:
                frac = np.where(leaving, np.clip((exit_x - self._x_prev) / dx, 0.0, 1.0), 1.0)
            self._advance(self._t_prev, frac * dt)
            if leaving.any():
                last = int(np.nonzero(leaving)[0][-1])
                melt = melt_layer_thickness_mm(
                    self.model, self._peak[last : last + 1], self._peak_j[last : last + 1]
                )
                t_j = float(self.model.joint_temperature(self._temp[last]))
                self._last = (
                    t_j,
                    float(self._peak_j[last]),
                    float(melt[0]),
                    self._peak[last].copy(),
                )
                self._keep(~leaving)
        if have_tf and (self._t_prev is None or time_s > self._t_prev):
            self._spawn(seam_position_mm)
        if self._t_prev is None or time_s > self._t_prev:
            self._t_prev, self._x_prev = time_s, seam_position_mm
        return self._state(time_s, feed_rate_mm_min, flags)

    def _state(self, time_s: float, feed_rate_mm_min: float, flags: list[str]) -> ThermalState:
        complete = self._last is not None
        if self._last is not None:
            t_j, peak_j, melt, peak = self._last
        elif self._x_entry.size:
            peak = self._peak[0].copy()
            t_j = float(self.model.joint_temperature(self._temp[0]))
            peak_j = float(self._peak_j[0])
            melt = float(melt_layer_thickness_mm(self.model, self._peak[:1], self._peak_j[:1])[0])
            flags.append("first pass not complete")
        else:
            peak = np.full(self.model.n_cells, math.nan)
            t_j = peak_j = melt = math.nan
        t_f = float(self._s_value[-1]) if self._s_time.size else math.nan
        if self._s_time.size:
            t_f = float(self._surface(np.asarray(time_s)))
        t_sim = (
            tool_pass_time_s(feed_rate_mm_min, tool_diameter_mm=self.config.tool_diameter_mm)
            if math.isfinite(feed_rate_mm_min) and feed_rate_mm_min > 0.0
            else math.nan
        )
        return ThermalState(
            time_s=time_s,
            valid=not flags,
            flag="; ".join(flags),
            tool_temperature_c=t_f,
            tool_pass_time_s=t_sim,
            joining_temperature_c=t_j,
            peak_joining_temperature_c=peak_j,
            melt_layer_thickness_mm=melt,
            depth_mm=self.model.depth_mm,
            peak_temperature_c=peak,
            pass_complete=complete,
            columns=int(self._x_entry.size),
        )
