"""Our temperature MPC with Table 2 and with the slow mode on the machine core (docs/control.md).

Usage (in the workspace, ``source scripts/env.sh``)::

    python scripts/compare_slow_mode.py

One 200 mm PE-HD / 6082 weld at 240 degC (seed 0) per feed rate (450, 600, 750 mm/min), with
and without the seam disturbances, for three temperature MPCs: the Table 2 model, the shipped
slow-mode model with a step reference, and with its default approach from the cold start. It
prints the mean error and sigma of the true T_F over 60-190 mm and the highest T_F above T_set.
Pure core (no ROS graph), about a minute.
"""

from __future__ import annotations

import sys

from fpj_common.jobs import WeldJobSpec
from fpj_control.core.force_controller import ForceController
from fpj_control.core.temperature_controller import (
    TemperatureController,
    TemperatureControllerConfig,
)
from fpj_control.core.temperature_model import (
    TABLE2_PEHD_6082,
    default_model_path,
    load_temperature_model,
)
from fpj_sim.core.config import MachineConfig
from fpj_studies.identify_force import mpc_force_law, run_weld

SETPOINT_C = 240.0


def main() -> int:
    """Print one line per (disturbances, feed rate); 0 on success."""
    slow = load_temperature_model(default_model_path(slow_mode=True))
    controllers = (
        ("Table 2", TemperatureControllerConfig(model=TABLE2_PEHD_6082)),
        ("slow, step", TemperatureControllerConfig(model=slow, reference_time_constant_s=0.0)),
        ("slow, approach", TemperatureControllerConfig(model=slow)),
    )
    print("mean error / sigma_TF / max T_F - T_set, K")
    for disturbances in (0.0, 1.0):
        for feed in (450.0, 600.0, 750.0):
            cells = []
            for name, config in controllers:
                trace = run_weld(
                    WeldJobSpec(
                        material="pehd_6082",
                        feed_rate_mm_min=feed,
                        temperature_setpoint_c=SETPOINT_C,
                        seam_length_mm=200.0,
                        seed=0,
                    ),
                    mpc_force_law(ForceController()),
                    temperature_controller=TemperatureController(config),
                    config=MachineConfig(disturbance_scale=disturbances),
                )
                x = trace.seam_position_mm
                error = trace.temperature_c[(x >= 60.0) & (x <= 190.0)] - SETPOINT_C
                top = trace.temperature_c.max() - SETPOINT_C
                cells.append(f"{name}: {error.mean():+.2f} / {error.std():.2f} / {top:.1f}")
            label = "on " if disturbances else "off"
            print(f"disturbances {label} {feed:4.0f} mm/min | " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
