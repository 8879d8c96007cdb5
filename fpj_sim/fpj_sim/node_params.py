"""Parameters of the machine node: names, defaults, descriptions, ranges (docs/sim.md)."""

from __future__ import annotations

from fpj_common.params import MACHINE_PROFILE_PARAM, ParamSpec
from fpj_sim.core.plant_table import TOOL_RUNOUT_MM
from fpj_sim.core.settings import DEFAULT_PARTICIPANTS

SPECS = (
    MACHINE_PROFILE_PARAM,
    ParamSpec("clock_mode", "realtime", "realtime (wall timer) or lockstep"),
    ParamSpec("real_time_factor", 1.0, "sim s per wall s (realtime)", 0.01, 100.0),
    ParamSpec("lockstep_participants", list(DEFAULT_PARTICIPANTS), "nodes to wait for"),
    ParamSpec("lockstep_timeout_s", 1.0, "longest wall wait per tick, s", 0.001, 60.0),
    ParamSpec("material", "pehd_6082", "preset of jobs without a material"),
    ParamSpec("noise_scale", 1.0, "factor on all sensor noise (0 = none)", 0.0, 10.0),
    ParamSpec("plant_model", "physical", "physical (thermal network) or ideal (eq. (7))"),
    ParamSpec("disturbance_scale", 1.0, "factor on the process disturbances", 0.0, 10.0),
    ParamSpec("runout_amplitude_mm", TOOL_RUNOUT_MM, "axial run-out of the tool, mm", 0.0, 0.5),
    ParamSpec("faults", "", "channel:kind:start_s[:duration_s[:magnitude]]; ..."),
    ParamSpec("fault_time_base", "feed", "fault times count from: feed or weld"),
    ParamSpec("dwell_s", 1.0, "force near F_set this long before the feed, s", 0.0, 30.0),
    ParamSpec(
        "feed_start_band_k",
        0.0,
        "after the dwell, wait for T_F >= T_set - this, K (0: off)",
        0.0,
        200.0,
    ),
    ParamSpec("feed_start_max_wait_s", 20.0, "longest wait for that T_F, s", 0.0, 60.0),
    ParamSpec("status_period_s", 0.1, "WeldStatus period while welding, s", 0.02, 10.0),
    ParamSpec("watchdog_force_hold_s", 0.1, "silent force MPC -> hold, s", 0.02, 10.0),
    ParamSpec("watchdog_force_abort_s", 1.0, "silent force MPC -> abort, s", 0.04, 60.0),
    ParamSpec("watchdog_temperature_hold_s", 0.3, "silent T MPC -> hold, s", 0.02, 10.0),
    ParamSpec("watchdog_temperature_abort_s", 2.0, "silent T MPC -> abort, s", 0.04, 60.0),
    ParamSpec("diagnostics_period_s", 1.0, "/diagnostics period, sim s", 0.02, 60.0),
)
