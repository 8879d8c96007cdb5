"""Aligned text tables of report rows (``fpj-bag report``, ``fpj-weld``, the seam quality).

A table is a sequence of columns ``(header, row key, format)`` over rows (dicts, e.g.
``WeldReport.row()``). A cell is the row's value under the key in the column's format, ``-``
for a non-finite number; a column whose key is in ``derived`` takes its text from a function
of the whole row instead (a cell made of several fields, like ``clamps n/E_t``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

#: one column: (header, row key, format)
Column = tuple[str, str, str]
#: a cell computed from the whole row
DerivedCell = Callable[[Mapping[str, object]], str]


def format_value(value: object, fmt: str) -> str:
    """One cell: ``-`` for a non-finite float, else ``fmt`` (``str(value)`` if it does not fit)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_number(value: object, fmt: str) -> str:
    """A number in ``fmt``; ``-`` for anything else (missing, non-finite, not a number)."""
    ok = isinstance(value, float | int) and not isinstance(value, bool) and math.isfinite(value)
    return fmt.format(value) if ok else "-"


def format_table(
    rows: Sequence[Mapping[str, object]],
    columns: Sequence[Column],
    derived: Mapping[str, DerivedCell] | None = None,
) -> str:
    """The rows as a right-aligned text table, one line per row under a header line."""
    derived = derived or {}

    def cell(row: Mapping[str, object], key: str, fmt: str) -> str:
        return derived[key](row) if key in derived else format_value(row.get(key, ""), fmt)

    table = [[header for header, _, _ in columns]]
    table += [[cell(row, key, fmt) for _, key, fmt in columns] for row in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(columns))]
    return "\n".join(
        "  ".join(c.rjust(w) for c, w in zip(line, widths, strict=True)) for line in table
    )


#: columns of the KPI table (``WeldReport.row()``)
REPORT_COLUMNS: tuple[Column, ...] = (
    ("weld", "weld_id", "{}"),
    ("v mm/min", "feed_rate_mm_min", "{:.0f}"),
    ("T_set °C", "temperature_setpoint_c", "{:.1f}"),
    ("T_F °C", "tool_temperature_c_mean", "{:.1f}"),
    ("σ_TF °C", "tool_temperature_c_std", "{:.2f}"),
    ("F_set N", "force_setpoint_n", "{:.0f}"),
    ("F_a N", "axial_force_n_mean", "{:.1f}"),
    ("σ_Fa N", "axial_force_n_std", "{:.1f}"),
    ("T_J °C", "joining_temperature_c_mean", "{:.1f}"),
    ("melt mm", "melt_layer_thickness_mm_mean", "{:.2f}"),
    ("T-MPC ms p95", "temperature_mpc_p95_ms", "{:.2f}"),
    ("F-MPC ms p95", "force_mpc_p95_ms", "{:.2f}"),
    ("clamps n/E_t", "clamps", "{}"),
    ("phase", "final_phase", "{}"),
    ("T_F max °C", "tool_temperature_max_c", "{:.1f}"),
    ("T_set clamps", "setpoints_clamped", "{}"),
    ("feed-forward", "target_unreachable", "{}"),
)

_REPORT_DERIVED: dict[str, DerivedCell] = {
    "clamps": lambda row: (
        f"{row.get('spindle_commands_clamped', 0)}/{row.get('plunge_commands_clamped', 0)}"
    ),
    "target_unreachable": lambda row: (
        "target unreachable" if row.get("target_unreachable") else "-"
    ),
}


def format_report_table(rows: Sequence[Mapping[str, object]]) -> str:
    """The KPI rows of ``WeldReport.row()`` as an aligned text table."""
    return format_table(rows, REPORT_COLUMNS, _REPORT_DERIVED)
