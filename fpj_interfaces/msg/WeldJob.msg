# A weld job: what the machine is asked to join. NaN means "not set / default".
string weld_id                  # empty: the machine assigns one
string material                 # preset: pehd_6082, pa6gf30_6082, ppscf_2024
float64 feed_rate_mm_min        # v, mm/min
float64 force_setpoint_n        # F_set, N
float64 temperature_setpoint_c  # T_F,set, degC (the temperature MPC's set-point)
float64 n_start_rpm             # spindle speed during the plunge and at feed start, 1/min
float64 seam_length_mm          # seam length, mm (> 70 mm: 60 mm run-in + 10 mm run-out)
uint32 seed                     # random seed of the simulated sensors and disturbances
bool temperature_control        # false: open-loop speed schedule below (system identification)
float64[] speed_schedule_position_mm   # seam positions where the speed steps, mm
float64[] speed_schedule_rpm           # speed from that position on, 1/min
float64 target_joining_temperature_c   # T_J target for the feed-forward, degC (NaN = off)
float64 target_melt_depth_mm           # melt-layer target for the feed-forward, mm (NaN = off)
