"""A ``--no-bags`` weld: no recorder, no file, and the same numbers as the weld with its bag.

Without bags the in-process graph runs no recorder and keeps the machine's sensor, axis and
status messages in memory as it publishes them; the study's KPIs come from those messages.
Run on the same seed with and without a bag, every KPI column must be identical.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from fpj_studies.campaign import campaign_rows
from fpj_studies.montecarlo import WeldSpec, draw_seed, run_weld
from fpj_studies.uncertainty import load_model

pytestmark = pytest.mark.ros

#: columns that differ between a weld with and without its bag
RUN_COLUMNS = ("wall_time_s", "bag")


def _spec(bag_dir: Path | None) -> WeldSpec:
    row = next(r for r in campaign_rows(["4"]) if r.name == "T4-v750-T240")
    return WeldSpec(row, "fpj", 1, draw_seed(5, 1), 90.0, load_model(), bag_dir)


def test_a_weld_without_a_bag_gives_the_numbers_of_its_bag(tmp_path: Path) -> None:
    domain = int(os.environ["FPJ_TEST_DOMAIN_ID"])
    with_bag = run_weld(_spec(tmp_path / "bag"), domain_id=domain)
    without = run_weld(_spec(None), domain_id=domain)
    assert with_bag["phase"] == "DONE", with_bag["message"]
    assert Path(with_bag["bag"]).is_dir()
    assert without["bag"] == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]  # nothing written without
    for name, value in with_bag.items():
        if name in RUN_COLUMNS:
            continue
        other = without[name]
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(other), name
        else:
            assert other == value, (name, value, other)
    # the comparison ran on real numbers, not on two empty rows
    assert without["phase"] == "DONE" and math.isfinite(without["t_std_k"])
    assert math.isfinite(without["f_std_n"]) and without["max_tf_c"] > 200.0
