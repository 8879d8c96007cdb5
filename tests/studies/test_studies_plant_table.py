"""The stored plant table is what its calibration derives from the PE-HD row."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fpj_sim.core.plant_table import THERMAL_ROWS
from fpj_studies.plant_calibration import derive_row

REFERENCE = "pehd_6082"


@pytest.mark.parametrize("material", sorted(set(THERMAL_ROWS) - {REFERENCE}))
def test_a_derived_row_is_the_derivation_of_the_calibrated_row(material: str) -> None:
    # scripts/calibrate_plant.py writes these rows with derive_row; a hand edit of either the
    # reference row or a derived one (or a change of derive_row) without a rerun fails here
    derived = derive_row(THERMAL_ROWS[REFERENCE], REFERENCE, material)
    stored = THERMAL_ROWS[material]
    for field in dataclasses.fields(stored):
        want, got = getattr(derived, field.name), getattr(stored, field.name)
        if isinstance(want, float):
            assert math.isclose(got, want, rel_tol=1e-12), (material, field.name, got, want)
        else:
            assert got == want, (material, field.name)
