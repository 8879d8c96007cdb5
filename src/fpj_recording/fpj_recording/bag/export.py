"""CSV export of weld bags: one CSV per topic, or one wide CSV resampled on a time grid."""

from __future__ import annotations

import csv
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .analysis import StationaryWindowConfig, WeldSeries, stationary_window
from .errors import BagConfigError, EmptyWindowError

if TYPE_CHECKING:
    from pathlib import Path

    from numpy.typing import NDArray

    from .reader import WeldBagReader

#: block messages: one CSV row per sample of these array fields
BLOCK_FIELDS = {
    "fpj_interfaces/msg/ForceTorque": ("axial_force_n", "torque_nm"),
    "fpj_interfaces/msg/ToolTemperature": ("temperature_c",),
}


def flatten_message(msg: Any, prefix: str = "") -> dict[str, Any]:
    """Scalar fields of a decoded message, nested names joined by ``.``.

    A ``builtin_interfaces/Time`` becomes one float field in s; arrays become ``;``-joined text.
    """
    out: dict[str, Any] = {}
    for name in msg.__dataclass_fields__:
        if name.startswith("__"):
            continue
        value = getattr(msg, name)
        key = f"{prefix}{name}"
        if hasattr(value, "sec") and hasattr(value, "nanosec"):
            out[f"{key}_s"] = value.sec + value.nanosec * 1e-9
        elif hasattr(value, "__dataclass_fields__"):
            out.update(flatten_message(value, f"{key}."))
        elif isinstance(value, np.ndarray | list | tuple):
            out[key] = ";".join(repr(float(v)) if isinstance(v, float) else str(v) for v in value)
        else:
            out[key] = value
    return out


def _topic_file(out_dir: Path, topic: str) -> Path:
    return out_dir / f"{topic.strip('/').replace('/', '__') or 'root'}.csv"


def export_topic_csvs(reader: WeldBagReader, out_dir: Path) -> list[Path]:
    """One CSV per topic in ``out_dir`` (created); block topics get one row per sample.

    Columns: ``log_time_s`` then the flattened fields; for blocks ``sample_time_s``,
    ``sample_index`` and one column per sample array instead of the arrays.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for topic, summary in sorted(reader.topics.items()):
        path = _topic_file(out_dir, topic)
        block = BLOCK_FIELDS.get(summary.msgtype)
        with path.open("w", newline="") as f:
            writer: csv.DictWriter[str] | None = None
            for log_ns, msg in reader.decoded(topic):
                rows = _rows(msg, log_ns, block)
                for row in rows:
                    if writer is None:
                        writer = csv.DictWriter(f, fieldnames=list(row))
                        writer.writeheader()
                    writer.writerow(row)
            if writer is None:
                f.write("log_time_s\n")
        written.append(path)
    return written


def _rows(msg: Any, log_ns: int, block: tuple[str, ...] | None) -> list[dict[str, Any]]:
    if block is None:
        return [{"log_time_s": log_ns * 1e-9, **flatten_message(msg)}]
    base = {k: v for k, v in flatten_message(msg).items() if k not in block}
    arrays = [np.asarray(getattr(msg, name), dtype=np.float64) for name in block]
    stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return [
        {
            "log_time_s": log_ns * 1e-9,
            "sample_time_s": stamp + i * msg.sample_period_s,
            "sample_index": int(msg.first_sequence) + i,
            **{name: float(a[i]) for name, a in zip(block, arrays, strict=True)},
            **base,
        }
        for i in range(len(arrays[0]))
    ]


def bin_mean(
    t_s: NDArray[np.float64], values: NDArray[np.float64], grid_s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Mean of the finite samples within +-half a grid step of each grid time (NaN if none)."""
    if grid_s.size == 0:
        return grid_s.copy()
    step = grid_s[1] - grid_s[0] if grid_s.size > 1 else 1.0
    idx = np.floor((t_s - grid_s[0]) / step + 0.5).astype(np.int64)
    ok = np.isfinite(values) & (idx >= 0) & (idx < grid_s.size)
    sums = np.bincount(idx[ok], weights=values[ok], minlength=grid_s.size)
    counts = np.bincount(idx[ok], minlength=grid_s.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), math.nan)


def hold(
    t_s: NDArray[np.float64], values: NDArray[np.float64], grid_s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Last value at or before each grid time (zero-order hold; NaN before the first)."""
    idx = np.searchsorted(t_s, grid_s, side="right") - 1
    out = np.full(grid_s.shape, math.nan)
    ok = idx >= 0
    out[ok] = values[idx[ok]]
    return out


#: most rows of a wide table (about 0.5 GB of CSV; 1 kHz over 2000 s of weld)
WIDE_MAX_ROWS = 2_000_000


def wide_table(
    series: WeldSeries,
    *,
    rate_hz: float = 50.0,
    window: StationaryWindowConfig | None = None,
) -> dict[str, NDArray[np.float64]]:
    """All weld quantities on one time grid (from the first to the last AxisState).

    Sample streams (T_F, F_a) are averaged per grid step, axis values interpolated, set-points,
    estimates and phase held. ``in_window`` is 1 inside the stationary window.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        msg = f"rate_hz must be finite and > 0, got {rate_hz}"
        raise BagConfigError(msg)
    t0, t1 = float(series.axis_t_s[0]), float(series.axis_t_s[-1])
    rows = math.floor((t1 - t0) * rate_hz + 1e-9) + 1
    if rows > WIDE_MAX_ROWS:
        msg = (
            f"a {rate_hz:g} Hz grid over {t1 - t0:.1f} s has {rows:.3g} rows, more than the "
            f"{WIDE_MAX_ROWS} a wide table may have: lower the rate "
            f"(at most {WIDE_MAX_ROWS / max(t1 - t0, 1e-9):.0f} Hz for this weld)"
        )
        raise BagConfigError(msg)
    grid = t0 + np.arange(0, rows) / rate_hz
    try:
        start, end = stationary_window(series, window)
        in_window = ((grid >= start) & (grid <= end)).astype(np.float64)
    except EmptyWindowError:
        in_window = np.zeros_like(grid)
    return {
        "time_s": grid,
        "phase": hold(series.axis_t_s, series.axis_phase, grid),
        "seam_position_mm": np.interp(grid, series.axis_t_s, series.seam_position_mm),
        "in_window": in_window,
        "tool_temperature_c": bin_mean(
            series.tool_temperature_t_s, series.tool_temperature_c, grid
        ),
        "temperature_setpoint_c": hold(
            series.temperature_setpoint_t_s, series.temperature_setpoint_c, grid
        ),
        "axial_force_n": bin_mean(series.axial_force_t_s, series.axial_force_n, grid),
        "force_setpoint_n": hold(series.force_setpoint_t_s, series.force_setpoint_n, grid),
        "torque_nm": bin_mean(series.axial_force_t_s, series.torque_nm, grid),
        "spindle_speed_rpm": np.interp(grid, series.axis_t_s, series.spindle_speed_rpm),
        "plunge_depth_mm": np.interp(grid, series.axis_t_s, series.plunge_depth_mm),
        "joining_temperature_c": hold(series.thermal_t_s, series.joining_temperature_c, grid),
        "melt_layer_thickness_mm": hold(series.thermal_t_s, series.melt_layer_thickness_mm, grid),
    }


def export_wide_csv(series: WeldSeries, path: Path, *, rate_hz: float = 50.0) -> Path:
    """Write :func:`wide_table` as one CSV."""
    table = wide_table(series, rate_hz=rate_hz)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = list(table)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for i in range(table["time_s"].size):
            writer.writerow([repr(float(table[c][i])) for c in columns])
    return path
