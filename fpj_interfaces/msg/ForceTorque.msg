# A block of dynamometer samples (axial force and spindle torque), uniformly sampled.
# Blocks keep the message rate low (rclpy moves about 4k msg/s per process) while the
# sampling stays at >= 1 kHz.
std_msgs/Header header          # stamp = measurement time of the first sample (sim time)
uint64 first_sequence           # index of the first sample since the machine started
float64 sample_period_s         # time between samples, s (0.001 at 1 kHz)
float64[] axial_force_n         # F_a, N, positive = tool pressing on the sheet
float64[] torque_nm             # M, spindle torque, N*m, positive = resisting the rotation
