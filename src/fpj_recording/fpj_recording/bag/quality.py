"""Seam-resolved weld quality: T_J and the predicted melt layer along the seam.

The paper's point (Meyer et al. 2021, sec. 7) is that the joining temperature T_J decides the
bond, and its melt-layer prediction is validated between 0.3 and 1 mm (Fig. 8). One mean per
weld hides a cold stretch, so this module maps every ``ThermalEstimate`` to the seam position
the tool had at its stamp (``AxisState.seam_position_mm`` interpolated in time) and evaluates
the *evaluated seam* -- the stationary window of ``fpj-bag report`` (run-in to
``seam_length - run-out``), on a grid of ``resolution_mm``:

- each grid point takes the estimate nearest to it along the seam; an invalid estimate (or a
  non-finite melt layer), or none within two estimate spacings, counts as *not in the window*
  (and as ``no estimate``);
- ``fraction_in_window``: share of the evaluated seam whose melt layer lies in
  ``[min_mm, max_mm]``;
- ``longest_outside_mm``: the longest contiguous stretch outside (where it starts, too);
- verdict ``PASS`` when ``fraction_in_window >= min_fraction`` and ``longest_outside_mm <=
  max_outside_mm`` (fpj's acceptance rule, both configurable; not the paper's), ``FAIL``
  otherwise, ``NO DATA`` without a single valid estimate on the evaluated seam.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .analysis import StationaryWindowConfig, WeldSeries, stationary_window
from .errors import BagConfigError
from .table import Column, DerivedCell, format_number, format_table

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from numpy.typing import NDArray

VERDICT_PASS, VERDICT_FAIL, VERDICT_NO_DATA = "PASS", "FAIL", "NO DATA"


def _empty() -> NDArray[np.float64]:
    return np.zeros(0, dtype=np.float64)


@dataclass(frozen=True)
class MeltWindowConfig:
    """Target window of the melt layer and the acceptance rule.

    Attributes:
        min_mm, max_mm: the melt-layer window (default 0.3-1.0 mm, the validated range of
            the paper's Fig. 8).
        min_fraction: least share of the evaluated seam in the window for ``PASS``.
        max_outside_mm: longest stretch outside the window still ``PASS``, mm.
        resolution_mm: grid step along the seam, mm.
    """

    min_mm: float = 0.3
    max_mm: float = 1.0
    min_fraction: float = 0.95
    max_outside_mm: float = 5.0
    resolution_mm: float = 0.1

    def __post_init__(self) -> None:
        """Validate."""
        values = (self.min_mm, self.max_mm, self.max_outside_mm, self.resolution_mm)
        if not all(math.isfinite(v) for v in (*values, self.min_fraction)):
            msg = f"melt window settings must be finite: {self}"
            raise BagConfigError(msg)
        if not 0.0 <= self.min_mm < self.max_mm:
            msg = f"melt window must satisfy 0 <= min < max, got {self.min_mm}..{self.max_mm} mm"
            raise BagConfigError(msg)
        if not 0.0 <= self.min_fraction <= 1.0:
            msg = f"min_fraction must lie in [0, 1], got {self.min_fraction}"
            raise BagConfigError(msg)
        if self.max_outside_mm < 0.0 or self.resolution_mm <= 0.0:
            msg = "max_outside_mm must be >= 0 and resolution_mm > 0"
            raise BagConfigError(msg)


def parse_melt_window(text: str) -> tuple[float, float]:
    """``"0.3-1.0"`` or ``"0.3,1.0"`` -> (0.3, 1.0) mm.

    Raises:
        BagConfigError: not two numbers with min < max.
    """
    parts = text.replace(",", " ").replace("-", " ").split() if text else []
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        msg = f"--melt-window takes MIN-MAX in mm (e.g. 0.3-1.0), got {text!r}"
        raise BagConfigError(msg) from None
    MeltWindowConfig(min_mm=lo, max_mm=hi)
    return lo, hi


@dataclass(frozen=True)
class SeamQuality:
    """Seam-resolved quality of one weld (see the module docstring)."""

    window_min_mm: float
    window_max_mm: float
    seam_start_mm: float
    seam_end_mm: float
    estimates: int
    fraction_in_window: float
    fraction_no_estimate: float
    longest_outside_mm: float
    longest_outside_start_mm: float
    melt_layer_min_mm: float
    melt_layer_max_mm: float
    joining_temperature_min_c: float
    joining_temperature_max_c: float
    verdict: str
    #: the profile along the seam: seam position of every estimate, its melt layer and T_J
    position_mm: NDArray[np.float64] = field(default_factory=_empty, repr=False, compare=False)
    melt_layer_mm: NDArray[np.float64] = field(default_factory=_empty, repr=False, compare=False)
    joining_temperature_c: NDArray[np.float64] = field(
        default_factory=_empty, repr=False, compare=False
    )

    def row(self) -> dict[str, float | int | str]:
        """Flat fields for the report row (prefix ``seam_``; the profile left out)."""
        names = (
            "window_min_mm",
            "window_max_mm",
            "seam_start_mm",
            "seam_end_mm",
            "estimates",
            "fraction_in_window",
            "fraction_no_estimate",
            "longest_outside_mm",
            "longest_outside_start_mm",
            "melt_layer_min_mm",
            "melt_layer_max_mm",
            "joining_temperature_min_c",
            "joining_temperature_max_c",
            "verdict",
        )
        return {f"seam_{name}": getattr(self, name) for name in names}


def estimate_positions_mm(series: WeldSeries) -> NDArray[np.float64]:
    """Seam position of the tool at each ThermalEstimate's stamp (interpolated), mm."""
    if series.thermal_t_s.size == 0 or series.axis_t_s.size == 0:
        return _empty()
    return np.interp(series.thermal_t_s, series.axis_t_s, series.seam_position_mm)


def _longest_run(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(length, start index) of the longest run of True in ``mask`` ((0, -1) if none)."""
    if not mask.any():
        return 0, -1
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[::2], edges[1::2]
    i = int(np.argmax(ends - starts))
    return int(ends[i] - starts[i]), int(starts[i])


def _nearest(xs: NDArray[np.floating[Any]], grid: NDArray[np.floating[Any]]) -> NDArray[np.intp]:
    """Index of the ``xs`` (sorted) nearest to each grid point."""
    hi = np.clip(np.searchsorted(xs, grid), 0, xs.size - 1)
    lo = np.clip(hi - 1, 0, xs.size - 1)
    return np.where(np.abs(xs[hi] - grid) < np.abs(grid - xs[lo]), hi, lo)


def seam_quality(
    series: WeldSeries,
    config: MeltWindowConfig | None = None,
    window: StationaryWindowConfig | None = None,
) -> SeamQuality:
    """Melt layer and T_J along the evaluated seam of one weld (module docstring).

    Raises:
        EmptyWindowError: the weld has no stationary window.
    """
    config = config or MeltWindowConfig()
    t0, t1 = stationary_window(series, window)
    x0 = float(np.interp(t0, series.axis_t_s, series.seam_position_mm))
    x1 = float(np.interp(t1, series.axis_t_s, series.seam_position_mm))
    # estimates exist only in FEED (the estimator publishes nothing else), so every one
    # belongs to this weld's seam
    x_est = estimate_positions_mm(series)
    valid = series.thermal_valid & np.isfinite(series.melt_layer_thickness_mm)
    order = np.argsort(x_est, kind="stable")
    xs = x_est[order]
    ms = np.where(valid, series.melt_layer_thickness_mm, math.nan)[order]
    tjs = np.where(series.thermal_valid, series.joining_temperature_c, math.nan)[order]
    n_grid = max(round((x1 - x0) / config.resolution_mm), 1)
    step = (x1 - x0) / n_grid
    grid = x0 + (np.arange(n_grid) + 0.5) * step
    on_seam = (xs >= x0) & (xs <= x1)
    nan = math.nan
    if not np.isfinite(ms[on_seam]).any():
        return SeamQuality(
            config.min_mm, config.max_mm, x0, x1, int(on_seam.sum()), 0.0, 1.0,
            x1 - x0, x0, nan, nan, nan, nan, VERDICT_NO_DATA, xs, ms, tjs,
        )  # fmt: skip
    nearest = _nearest(xs, grid)
    spacing = float(np.median(np.diff(xs))) if xs.size > 1 else step
    # a grid point farther than two estimate spacings from any estimate has none
    at_grid = np.where(np.abs(xs[nearest] - grid) <= 2.0 * spacing + step, ms[nearest], nan)
    inside = (at_grid >= config.min_mm) & (at_grid <= config.max_mm)
    length, start = _longest_run(~inside)
    fraction = float(inside.mean())
    outside_mm = length * step
    seam_melt, seam_tj = ms[on_seam], tjs[on_seam]
    ok = fraction >= config.min_fraction and outside_mm <= config.max_outside_mm + 1e-9
    return SeamQuality(
        window_min_mm=config.min_mm,
        window_max_mm=config.max_mm,
        seam_start_mm=x0,
        seam_end_mm=x1,
        estimates=int(on_seam.sum()),
        fraction_in_window=fraction,
        fraction_no_estimate=float((~np.isfinite(at_grid)).mean()),
        longest_outside_mm=outside_mm,
        longest_outside_start_mm=float(grid[start] - step / 2.0) if length else nan,
        melt_layer_min_mm=float(np.nanmin(seam_melt)) if np.isfinite(seam_melt).any() else nan,
        melt_layer_max_mm=float(np.nanmax(seam_melt)) if np.isfinite(seam_melt).any() else nan,
        joining_temperature_min_c=float(np.nanmin(seam_tj)) if np.isfinite(seam_tj).any() else nan,
        joining_temperature_max_c=float(np.nanmax(seam_tj)) if np.isfinite(seam_tj).any() else nan,
        verdict=VERDICT_PASS if ok else VERDICT_FAIL,
        position_mm=xs,
        melt_layer_mm=ms,
        joining_temperature_c=tjs,
    )


#: columns of the seam-quality table: (header, row key, format)
SEAM_COLUMNS: tuple[Column, ...] = (
    ("weld", "weld_id", "{}"),
    ("seam mm", "seam_range", "{}"),
    ("melt window mm", "seam_window", "{}"),
    ("in window", "seam_fraction_in_window", "{:.1%}"),
    ("longest outside mm", "seam_longest_outside_mm", "{:.1f}"),
    ("at mm", "seam_longest_outside_start_mm", "{:.1f}"),
    ("melt min..max mm", "seam_melt_range", "{}"),
    ("T_J min..max °C", "seam_tj_range", "{}"),
    ("verdict", "seam_verdict", "{}"),
)


def _range(lo: str, hi: str, fmt: str) -> DerivedCell:
    """A ``min..max`` cell of two row fields."""
    return lambda row: f"{format_number(row.get(lo), fmt)}..{format_number(row.get(hi), fmt)}"


_SEAM_DERIVED: dict[str, DerivedCell] = {
    "seam_range": _range("seam_seam_start_mm", "seam_seam_end_mm", "{:.0f}"),
    "seam_window": _range("seam_window_min_mm", "seam_window_max_mm", "{:g}"),
    "seam_melt_range": _range("seam_melt_layer_min_mm", "seam_melt_layer_max_mm", "{:.2f}"),
    "seam_tj_range": _range(
        "seam_joining_temperature_min_c", "seam_joining_temperature_max_c", "{:.1f}"
    ),
}


def format_seam_table(rows: Sequence[Mapping[str, object]]) -> str:
    """The seam-quality fields of report rows as an aligned text table."""
    return format_table(rows, SEAM_COLUMNS, _SEAM_DERIVED)
