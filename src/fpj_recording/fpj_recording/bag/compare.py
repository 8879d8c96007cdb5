"""``fpj-bag compare``: the KPIs of several welds side by side, and one overlay plot.

Each bag is evaluated as ``fpj-bag report`` does (stationary window, seam quality); the table
has one column per bag and, for every bag after the first, its difference to the first. The
plot overlays T_F, F_a, n, E_t and T_J (and the melt layer) of every weld over the seam
position (FEED phase).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from fpj_common.phases import WeldPhase

from .analysis import WeldReport, WeldSeries
from .quality import SeamQuality

if TYPE_CHECKING:
    from pathlib import Path

#: compared quantities: (label, row key, format)
COMPARED = (
    ("T_F mean °C", "tool_temperature_c_mean", "{:.2f}"),
    ("σ_TF °C", "tool_temperature_c_std", "{:.3f}"),
    ("F_a mean N", "axial_force_n_mean", "{:.1f}"),
    ("σ_Fa N", "axial_force_n_std", "{:.1f}"),
    ("T_J mean °C", "joining_temperature_c_mean", "{:.2f}"),
    ("melt mean mm", "melt_layer_thickness_mm_mean", "{:.3f}"),
    ("seam in window %", "seam_fraction_in_window", "{:.1%}"),
    ("longest outside mm", "seam_longest_outside_mm", "{:.1f}"),
    ("T_J min °C", "seam_joining_temperature_min_c", "{:.1f}"),
    ("T_J max °C", "seam_joining_temperature_max_c", "{:.1f}"),
    ("T-MPC p95 ms", "temperature_mpc_p95_ms", "{:.2f}"),
    ("F-MPC p95 ms", "force_mpc_p95_ms", "{:.2f}"),
    ("clamps n", "spindle_commands_clamped", "{}"),
    ("clamps E_t", "plunge_commands_clamped", "{}"),
    ("verdict", "seam_verdict", "{}"),
    ("phase", "final_phase", "{}"),
)


@dataclass(frozen=True)
class ComparedWeld:
    """One weld of a comparison: its series, report and seam quality."""

    name: str
    series: WeldSeries
    report: WeldReport
    quality: SeamQuality

    def row(self) -> dict[str, Any]:
        """The report row with the seam quality."""
        return {**self.report.row(), **self.quality.row()}


def _fmt(value: Any, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def comparison_table(welds: Sequence[ComparedWeld]) -> str:
    """Text table: one row per quantity, a column per weld and its Δ to the first weld."""
    rows = [w.row() for w in welds]
    header = ["", *[w.name for w in welds], *[f"Δ {w.name}" for w in welds[1:]]]
    table = [header]
    for label, key, fmt in COMPARED:
        values = [r.get(key, math.nan) for r in rows]
        cells = [label, *[_fmt(v, fmt) for v in values]]
        base = values[0]
        for v in values[1:]:
            numeric = isinstance(v, int | float) and isinstance(base, int | float)
            if numeric and not isinstance(v, bool):
                cells.append(_fmt(v - base, fmt.replace("{:", "{:+") if "{:" in fmt else fmt))
            else:
                cells.append("same" if v == base else "differs")
        table.append(cells)
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    return "\n".join(
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in table
    )


def plot_comparison(welds: Sequence[ComparedWeld], path: Path, *, dpi: int = 110) -> Path:
    """Overlay of T_F, F_a, n, E_t, T_J and the melt layer of every weld over the seam."""
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .export import wide_table

    rows = (
        ("tool_temperature_c", "T_F in °C"),
        ("axial_force_n", "F_a in N"),
        ("spindle_speed_rpm", "n in 1/min"),
        ("plunge_depth_mm", "E_t in mm"),
        ("joining_temperature_c", "T_J in °C"),
    )
    fig, axes = plt.subplots(len(rows) + 1, 1, figsize=(10, 12), sharex=True, squeeze=False)
    for weld in welds:
        table = wide_table(weld.series, rate_hz=50.0)
        feed = table["phase"] == WeldPhase.FEED
        x = table["seam_position_mm"][feed]
        for i, (name, _) in enumerate(rows):
            axes[i][0].plot(x, table[name][feed], lw=0.8, label=weld.name)
        q = weld.quality
        axes[-1][0].plot(q.position_mm, q.melt_layer_mm, lw=0.8, label=weld.name)
    for i, (_, label) in enumerate(rows):
        axes[i][0].set_ylabel(label)
        axes[i][0].grid(visible=True, lw=0.3)
    q0 = welds[0].quality
    axes[-1][0].axhspan(q0.window_min_mm, q0.window_max_mm, color="tab:green", alpha=0.12)
    axes[-1][0].set_ylabel("melt layer in mm")
    axes[-1][0].grid(visible=True, lw=0.3)
    axes[-1][0].set_xlabel("seam position x in mm (FEED)")
    axes[0][0].legend(loc="lower right", fontsize=7)
    del np
    fig.suptitle("fpj-bag compare (melt-layer window shaded)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
