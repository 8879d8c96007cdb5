# fpj_sim machine node parameters for jobs on the ppscf_2024 preset (docs/sim.md).
# Use: ros2 run fpj_sim machine --ros-args --params-file $(ros2 pkg prefix fpj_sim)/share/fpj_sim/config/ppscf_2024.yaml
machine:
  ros__parameters:
    machine_profile: heller_mch250      # limits: share/fpj_common/config/machines/<name>.yaml (or a path)
    material: ppscf_2024                 # preset of jobs that leave WeldJob.material empty
    clock_mode: realtime            # realtime | lockstep
    real_time_factor: 1.0           # sim s per wall s (realtime)
    lockstep_participants: [force_mpc, temperature_mpc, tj_estimator]
    lockstep_timeout_s: 1.0         # longest wall-time wait per tick (lockstep), s
    noise_scale: 1.0                # 0 = noise-free sensors (system identification checks)
    plant_model: physical           # physical (thermal network, disturbances) | ideal (eq. (7))
    disturbance_scale: 1.0          # factor on the seeded process disturbances (0 = none)
    runout_amplitude_mm: 0.0729       # tool run-out (calibrated, fpj_sim core/plant_table.py) -> sigma_F about 260 N at 2000 N
    faults: ""                      # e.g. "temperature:dropout:5:1; torque:torque_jump:8:0:0.3"
    fault_time_base: feed           # fault times count from the feed start (or: weld)
    dwell_s: 1.0                    # force near F_set this long before the feed starts, s
    feed_start_band_k: 0.0          # then wait for T_F >= T_set - this, K (0: no wait;
                                    # the fpj profile's start: 50, docs/control.md)
    feed_start_max_wait_s: 20.0     # longest wait for that T_F, then feed anyway, s
    status_period_s: 0.1            # WeldStatus period while welding, s
    watchdog_force_hold_s: 0.1
    watchdog_force_abort_s: 1.0
    watchdog_temperature_hold_s: 0.3
    watchdog_temperature_abort_s: 2.0
    diagnostics_period_s: 1.0
