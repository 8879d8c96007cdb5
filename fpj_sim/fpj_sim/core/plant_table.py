"""Physical plant parameters per material combination (docs/sim.md, "The physical plant").

``THERMAL_ROWS`` is written by ``scripts/calibrate_plant.py`` (do not edit by hand: rerun the
script): the PE-HD / EN AW-6082-T6 thermal network is calibrated against the paper's Table 2
(via ``fpj-sysid``'s fit on the simulated Table 1 protocol) and the reachable operating
points of Tables 4–6; the two other rows are derived from it by the layer properties
(``derive_row``). The process disturbances of a combination are not here: they are the
material database's (``fpj_common.materials.MaterialCombination.process_disturbances``),
joined to the thermal row by :func:`plant_params`.
"""

from __future__ import annotations

from fpj_common.errors import MaterialError
from fpj_common.materials import get_combination
from fpj_sim.core.plant import PlantParams
from fpj_sim.errors import UnknownMaterialError

#: the tool's axial run-out (face wobble, a sinusoid at n/60), mm: one number for the tool,
#: scaled by ``calibrate_plant.py --disturbances`` to the paper's σ_Fa over Tables 4–6
TOOL_RUNOUT_MM = 0.07288725216655606

THERMAL_ROWS: dict[str, PlantParams] = {
    "pehd_6082": PlantParams(
        zone_capacity_j_k=0.8069061262935551,
        zone_loss_w_k=1.3296442394240227,
        zone_loss_quadratic_w_k2=6.0679133246972774e-05,
        zone_surround_w_k=28.33065310039578,
        zone_advection_w_k_per_mm_min=0.0005361934951425635,
        surround_capacity_j_k=41.138394118923635,
        surround_loss_w_k=0.0,
        surround_advection_w_k_per_mm_min=0.004221839372087935,
        surround_loss_quadratic_w_k2=0.0001816047120280855,
        heat_into_sheet=0.9,
        tip_lag_s=0.3,
        friction_velocity_coeff_s_m=0.6,
        friction_reference_speed_rpm=150.0,
    ),
    "pa6gf30_6082": PlantParams(
        zone_capacity_j_k=0.815869099414825,
        zone_loss_w_k=1.3856699998746325,
        zone_loss_quadratic_w_k2=6.0679133246972774e-05,
        zone_surround_w_k=28.33065310039578,
        zone_advection_w_k_per_mm_min=0.0005361934951425635,
        surround_capacity_j_k=41.59535225658682,
        surround_loss_w_k=0.0,
        surround_advection_w_k_per_mm_min=0.004221839372087935,
        surround_loss_quadratic_w_k2=0.0001816047120280855,
        heat_into_sheet=0.9,
        tip_lag_s=0.3,
        friction_velocity_coeff_s_m=0.6,
        friction_reference_speed_rpm=150.0,
    ),
    "ppscf_2024": PlantParams(
        zone_capacity_j_k=0.5698390347296246,
        zone_loss_w_k=1.0586957749572106,
        zone_loss_quadratic_w_k2=6.0679133246972774e-05,
        zone_surround_w_k=14.026588508554944,
        zone_advection_w_k_per_mm_min=0.0003667298719863953,
        surround_capacity_j_k=29.052032239157818,
        surround_loss_w_k=0.0,
        surround_advection_w_k_per_mm_min=0.0028875296446132298,
        surround_loss_quadratic_w_k2=0.0001816047120280855,
        heat_into_sheet=0.9,
        tip_lag_s=0.3,
        friction_velocity_coeff_s_m=0.6,
        friction_reference_speed_rpm=150.0,
    ),
}


def plant_params(material: str) -> PlantParams:
    """The physical plant of a material combination: its thermal row and its disturbances.

    The disturbances are read from the material database at every call.

    Raises:
        UnknownMaterialError: no row for ``material``.
    """
    try:
        row = THERMAL_ROWS[material]
        combination = get_combination(material)
    except (KeyError, MaterialError):
        msg = f"no physical plant for material {material!r} (known: {', '.join(THERMAL_ROWS)})"
        raise UnknownMaterialError(msg) from None
    return row.with_disturbances(combination.process_disturbances)


#: every combination's full plant (thermal row + database disturbances) at import time
PLANT_TABLE: dict[str, PlantParams] = {name: plant_params(name) for name in THERMAL_ROWS}
