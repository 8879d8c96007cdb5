"""Node names of the fpj graph: a contract between the machine, the controllers and the tools.

The machine waits in lock-step for the acknowledgements of :data:`LOCKSTEP_PARTICIPANTS`
(a participant acknowledges under its node name, docs/design.md "Time and lock-step"); the
recorder, ``fpj-replay``, the in-process graph and the fault campaign find the nodes by these
names. Plain strings, no rclpy: the simulator core imports them too.
"""

from __future__ import annotations

#: the (simulated or real) machine
MACHINE = "machine"
#: the force MPC (fpj_control)
FORCE_MPC = "force_mpc"
#: the temperature MPC (fpj_control)
TEMPERATURE_MPC = "temperature_mpc"
#: the joining-temperature estimator (fpj_thermal)
TJ_ESTIMATOR = "tj_estimator"
#: the weld recorder (fpj_recording)
WELD_RECORDER = "weld_recorder"

#: the nodes the machine waits for each tick in lock-step (controllers and estimator)
LOCKSTEP_PARTICIPANTS = (FORCE_MPC, TEMPERATURE_MPC, TJ_ESTIMATOR)
#: every node of the full graph
ALL_NODES = (MACHINE, *LOCKSTEP_PARTICIPANTS, WELD_RECORDER)
