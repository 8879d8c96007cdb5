"""Issue 16 acceptance on the pure machine core: the physical plant's calibration targets.

(i) The paper's identification (Table 1, realistic sensor noise, the plant's disturbances)
returns Table 2 within 10 % with kappa_fit 80–97 % per set; (ii) every row of Tables 4–6 is
reachable within the temperature MPC's 150–1200 1/min. The ROS-graph version of (i) is
``tests/sysid/test_sysid_protocol.py``; ``scripts/calibrate_plant.py --check`` prints both.
"""

from __future__ import annotations

import pytest

from fpj_sim.core.config import MachineConfig
from fpj_sim.core.plant_table import PLANT_TABLE
from fpj_studies.plant_calibration import SPEED_RANGE_RPM, identify, reachability

#: whole identification protocols and steady-state searches on the machine core (seconds)
pytestmark = pytest.mark.slow


def test_identified_eq7_is_table2_within_10_percent_with_kappa_80_to_97() -> None:
    fit = identify(MachineConfig(), seed=1)
    assert all(abs(e) <= 0.10 for e in fit.relative_errors), fit.relative_errors
    kappas = fit.fit.kappa_fit_percent
    assert all(80.0 <= k <= 97.0 for k in kappas), kappas


def test_ideal_plant_is_identified_almost_exactly() -> None:
    """The same protocol on the ideal plant (eq. (7) itself) recovers it: the fit is sound."""
    fit = identify(MachineConfig(plant_model="ideal"), seed=1)
    assert all(abs(e) <= 0.06 for e in fit.relative_errors), fit.relative_errors
    assert min(fit.fit.kappa_fit_percent) > 97.0


@pytest.mark.parametrize("material", sorted(PLANT_TABLE))
def test_every_operating_point_of_tables_4_to_6_is_reachable(material: str) -> None:
    low, high = SPEED_RANGE_RPM
    rows = [r for r in reachability(PLANT_TABLE) if r[1] == material]
    assert rows
    for table, _, v, setpoint, speed in rows:
        assert low <= speed <= high, (table, v, setpoint, speed)
