"""Topic and service names of the fpj graph, in one place.

Every node takes these as defaults; a node may still be remapped with ``--ros-args -r``.
"""

from __future__ import annotations

CLOCK = "/clock"

# machine outputs (the simulated machine, or a real one)
FORCE_TORQUE = "/fpj/machine/force_torque"
TOOL_TEMPERATURE = "/fpj/machine/tool_temperature"
AXIS_STATE = "/fpj/machine/axis_state"
WELD_STATUS = "/fpj/machine/weld_status"
MACHINE_DIAGNOSTICS = "/diagnostics"

# machine inputs
SPINDLE_COMMAND = "/fpj/machine/spindle_command"
PLUNGE_COMMAND = "/fpj/machine/plunge_command"
START_WELD = "/fpj/machine/start_weld"
ABORT_WELD = "/fpj/machine/abort_weld"

# controllers (fpj_control)
TEMPERATURE_MPC_DIAGNOSTICS = "/fpj/control/temperature/diagnostics"
FORCE_MPC_DIAGNOSTICS = "/fpj/control/force/diagnostics"
TEMPERATURE_SETPOINT = "/fpj/control/temperature/setpoint"
FORCE_SETPOINT = "/fpj/control/force/setpoint"

# thermal estimator (fpj_thermal)
THERMAL_ESTIMATE = "/fpj/thermal/estimate"

# weld recorder (fpj_recording): what became of each weld's bag (DiagnosticArray, not recorded)
RECORDER_DIAGNOSTICS = "/diagnostics"

# lock-step bookkeeping (see docs/design.md)
LOCKSTEP_ACK = "/fpj/lockstep/ack"

#: every topic a weld bag records by default
WELD_TOPICS = (
    FORCE_TORQUE,
    TOOL_TEMPERATURE,
    AXIS_STATE,
    WELD_STATUS,
    SPINDLE_COMMAND,
    PLUNGE_COMMAND,
    TEMPERATURE_MPC_DIAGNOSTICS,
    FORCE_MPC_DIAGNOSTICS,
    TEMPERATURE_SETPOINT,
    FORCE_SETPOINT,
    THERMAL_ESTIMATE,
)
