"""Fig. 7 style plot of a weld (Meyer et al. 2021): T_F, F_a, n, E_t and T_J over time and seam."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib as mpl

mpl.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.backend_bases import FigureCanvasBase

from fpj_common.phases import WeldPhase

from .analysis import StationaryWindowConfig, WeldSeries, stationary_window
from .errors import BagConfigError, EmptyWindowError
from .export import wide_table
from .quality import MeltWindowConfig, seam_quality

if TYPE_CHECKING:
    from pathlib import Path

ROWS = (
    ("tool_temperature_c", "temperature_setpoint_c", "T_F in °C"),
    ("axial_force_n", "force_setpoint_n", "F_a in N"),
    ("spindle_speed_rpm", None, "n in 1/min"),
    ("plunge_depth_mm", None, "E_t in mm"),
    ("joining_temperature_c", None, "T_J in °C"),
    ("melt_layer_thickness_mm", None, "melt layer in mm"),
)


def plot_weld(
    series: WeldSeries,
    path: Path,
    *,
    window: StationaryWindowConfig | None = None,
    melt: MeltWindowConfig | None = None,
    dpi: int = 110,
) -> Path:
    """Write a PNG: one row per quantity, left column vs time, right column vs seam position.

    The set-points are dashed, the stationary window is shaded (when it is not empty); the
    melt-layer row shows the target window (``melt``) as a band and, over the seam, the seam
    quality verdict (``fpj_recording.bag.quality``).

    Raises:
        BagConfigError: ``path`` names a format matplotlib cannot write (by its suffix).
    """
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix.lstrip(".").lower()
    if suffix and suffix not in formats:
        msg = (
            f"cannot plot to {path}: unknown image format .{suffix} ({', '.join(sorted(formats))})"
        )
        raise BagConfigError(msg)
    melt = melt or MeltWindowConfig()
    table = wide_table(series, rate_hz=50.0, window=window)
    start: float | None
    end: float | None
    try:
        start, end = stationary_window(series, window)
    except EmptyWindowError:
        start = end = None
    feed = table["phase"] == WeldPhase.FEED
    fig, axes = plt.subplots(len(ROWS), 2, figsize=(12, 12), sharex="col", squeeze=False)
    t = table["time_s"] - table["time_s"][0]
    t0 = float(table["time_s"][0])
    for row, (name, setpoint, label) in enumerate(ROWS):
        for col, (x, mask) in enumerate(((t, slice(None)), (table["seam_position_mm"], feed))):
            ax = axes[row][col]
            ax.plot(x[mask], table[name][mask], lw=0.9, label=label.split(" ")[0])
            if setpoint is not None:
                ax.plot(x[mask], table[setpoint][mask], "--", lw=0.9, label="set-point")
                ax.legend(loc="lower right", fontsize=7)
            if start is not None and end is not None:
                if col == 0:
                    ax.axvspan(start - t0, end - t0, color="tab:green", alpha=0.12)
                else:
                    lo = float(table["seam_position_mm"][table["time_s"] >= start][0])
                    hi = float(table["seam_position_mm"][table["time_s"] <= end][-1])
                    ax.axvspan(lo, hi, color="tab:green", alpha=0.12)
            if name == "melt_layer_thickness_mm":
                ax.axhspan(melt.min_mm, melt.max_mm, color="tab:orange", alpha=0.12)
            ax.grid(visible=True, lw=0.3)
            if col == 0:
                ax.set_ylabel(label)
    try:
        q = seam_quality(series, melt, window)
        axes[-1][1].set_title(
            f"melt layer in {melt.min_mm:g}-{melt.max_mm:g} mm on {q.fraction_in_window:.1%} "
            f"of the evaluated seam, longest outside {q.longest_outside_mm:.1f} mm: {q.verdict}",
            fontsize=8,
        )
    except EmptyWindowError:
        pass
    axes[-1][0].set_xlabel("time since weld start in s")
    axes[-1][1].set_xlabel("seam position x in mm (FEED)")
    job = series.job
    fig.suptitle(
        f"{series.weld_id}: {job.get('material', '')}, v = {job.get('feed_rate_mm_min', '?')} "
        f"mm/min, T_F,set = {job.get('temperature_setpoint_c', '?')} °C, "
        f"F_a,set = {job.get('force_setpoint_n', '?')} N (stationary window shaded)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
