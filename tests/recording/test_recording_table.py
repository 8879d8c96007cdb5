"""One table formatter for the KPI table and the seam-quality table (``bag/table.py``)."""

from __future__ import annotations

import math

from fpj_recording.bag.quality import format_seam_table
from fpj_recording.bag.table import format_report_table, format_table, format_value

ROW = {
    "weld_id": "w1",
    "feed_rate_mm_min": 450.0,
    "tool_temperature_c_mean": 240.04,
    "tool_temperature_c_std": math.nan,
    "spindle_commands_clamped": 3,
    "plunge_commands_clamped": 1,
    "target_unreachable": True,
    "final_phase": "DONE",
    "seam_seam_start_mm": 60.0,
    "seam_seam_end_mm": 190.0,
    "seam_window_min_mm": 0.3,
    "seam_window_max_mm": 1.0,
    "seam_melt_layer_min_mm": math.nan,
    "seam_melt_layer_max_mm": 0.81234,
    "seam_fraction_in_window": 0.9712,
    "seam_verdict": "PASS",
}


def test_cells_follow_the_format_and_dash_what_is_not_finite() -> None:
    assert format_value(240.04, "{:.1f}") == "240.0"
    assert format_value(math.nan, "{:.1f}") == "-"
    assert format_value("DONE", "{:.1f}") == "DONE"  # a text in a number column stays text


def test_columns_are_right_aligned_under_their_headers() -> None:
    text = format_table([{"a": 1.0}, {"a": 123.456}], [("value", "a", "{:.2f}")])
    assert text.splitlines() == [" value", "  1.00", "123.46"]


def test_the_report_table_has_the_derived_cells() -> None:
    header, line = format_report_table([ROW]).splitlines()
    assert header.split()[:3] == ["weld", "v", "mm/min"]
    cells = line.split()
    assert cells[:4] == ["w1", "450", "240.0", "-"]  # T_set missing (empty), T_F, σ_TF NaN
    assert "3/1" in cells and "DONE" in cells  # clamps n/E_t, phase
    assert line.endswith("target unreachable")


def test_the_seam_table_shows_ranges_of_two_fields() -> None:
    line = format_seam_table([ROW]).splitlines()[1]
    assert "60..190" in line and "0.3..1" in line and "-..0.81" in line
    assert "97.1%" in line and line.endswith("PASS")
