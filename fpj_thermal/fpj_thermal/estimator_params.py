"""Parameters of the tj_estimator node: names, defaults, descriptions, ranges, validation."""

from __future__ import annotations

import math
from typing import Any

from fpj_common.jobs import target_problem
from fpj_common.materials import get_combination
from fpj_common.params import ParamSpec
from fpj_thermal.core.estimator import EstimatorConfig
from fpj_thermal.core.fdm import SolverConfig
from fpj_thermal.core.materials import preset_stack
from fpj_thermal.errors import ThermalError

NAN = math.nan
PARAMS = (
    ParamSpec("material", "pehd_6082", "preset used until a WeldJob names one"),
    ParamSpec("cells_per_layer", 50, "FDM cells per layer", min=5, max=400),
    ParamSpec("backing_thickness_mm", 20.0, "steel backing plate, mm", min=1.0, max=200.0),
    ParamSpec("latent_heat", True, "melting of the plastic as an apparent c_p peak"),
    ParamSpec("contact_resistance_m2k_w", 0.0, "contact resistance, m2K/W", min=0.0, max=0.1),
    ParamSpec("update_period_s", 0.1, "estimate / set-point period, s", min=0.02, max=1.0),
    ParamSpec("stale_after_s", 0.25, "T_F older than this is missing, s", min=0.01, max=5.0),
    ParamSpec("target_joining_temperature_c", NAN, "T_J target (NaN: the job's / off)"),
    ParamSpec("target_melt_depth_mm", NAN, "melt-layer target, mm (NaN: the job's / off)"),
    ParamSpec("publish_profile", True, "publish the peak-temperature profile"),
    ParamSpec(
        "fdm_backend",
        "compiled",
        "FDM step: compiled (Numba kernel) or numpy (the reference); same results bit for bit",
    ),
)


def build(values: dict[str, Any]) -> dict[str, Any]:
    """Validate a parameter set (raises ThermalError, a ValueError, when invalid).

    The targets get StartWeld's check (:func:`fpj_common.jobs.target_problem`) against the
    ``material`` parameter's combination; their reachability depends on the feed rate, which
    only the weld knows: the feed-forward checks it then (clamps and flags, docs/thermal.md).
    """
    preset_stack(values["material"])  # unknown preset -> MaterialError
    for name in ("target_joining_temperature_c", "target_melt_depth_mm"):
        v = values[name]
        if not math.isnan(v) and not (math.isfinite(v) and v > 0.0):
            msg = f"{name} must be NaN (off) or finite and > 0, got {v}"
            raise ThermalError(msg)
    problem = target_problem(
        get_combination(values["material"]),
        values["target_joining_temperature_c"],
        values["target_melt_depth_mm"],
    )
    if problem:
        msg = f"{problem} (material {values['material']})"
        raise ThermalError(msg)
    EstimatorConfig(stale_after_s=values["stale_after_s"])
    SolverConfig(backend=values["fdm_backend"])
    return dict(values)
