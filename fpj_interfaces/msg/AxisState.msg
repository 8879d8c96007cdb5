# Machine axis state, published once per machine tick.
std_msgs/Header header          # stamp = time this state was sampled (sim time)
string weld_id                  # weld in progress, empty when idle
uint8 phase                     # WeldStatus.PHASE_* constant
float64 spindle_speed_rpm       # n, 1/min, measured
float64 spindle_acceleration_rpm_s  # dn/dt, 1/min/s, measured
float64 plunge_depth_mm         # E_t, mm below the sheet surface (negative = above it)
float64 plunge_rate_mm_s        # dE_t/dt, mm/s
float64 feed_rate_mm_min        # v, mm/min, actual
float64 seam_position_mm        # x, mm along the seam from the start point
float64 seam_length_mm          # length of the seam of this weld, mm
