"""Process disturbances along the seam, one set per material combination (generated data).

Written by ``scripts/calibrate_plant.py --disturbances`` (do not edit by hand: rerun the
script); read only through the material database,
``fpj_common.materials.MaterialCombination.process_disturbances``, which documents each field
and where its value comes from (docs/sim.md, "Process disturbances" and "Calibration").
"""

from __future__ import annotations

PROCESS_DISTURBANCES: dict[str, dict[str, float]] = {
    "pehd_6082": {
        "friction_variation": 0.1350247005485481,
        "friction_correlation_mm": 15.0,
        "contact_variation": 0.0,
        "contact_correlation_mm": 20.0,
        "thickness_variation_mm": 0.0,
        "thickness_correlation_mm": 20.0,
        "advection_variation": 0.0,
        "advection_correlation_mm": 20.0,
        "friction_temperature_scale_k": 0.0,
        "friction_reference_temperature_c": 240.0,
    },
    "pa6gf30_6082": {
        "friction_variation": 0.19218387366154815,
        "friction_correlation_mm": 15.0,
        "contact_variation": 0.0,
        "contact_correlation_mm": 20.0,
        "thickness_variation_mm": 0.0,
        "thickness_correlation_mm": 20.0,
        "advection_variation": 0.0,
        "advection_correlation_mm": 20.0,
        "friction_temperature_scale_k": 0.0,
        "friction_reference_temperature_c": 240.0,
    },
    "ppscf_2024": {
        "friction_variation": 0.25,
        "friction_correlation_mm": 15.0,
        "contact_variation": 0.0,
        "contact_correlation_mm": 20.0,
        "thickness_variation_mm": 0.0,
        "thickness_correlation_mm": 20.0,
        "advection_variation": 0.0,
        "advection_correlation_mm": 20.0,
        "friction_temperature_scale_k": 0.0,
        "friction_reference_temperature_c": 240.0,
    },
}
