# Spindle command. The machine clamps it to its limits (counted in WeldStatus) and ignores
# non-finite values (counted too).
uint8 MODE_SPEED=0              # go to speed_rpm at the machine's acceleration limit
uint8 MODE_ACCELERATION=1       # accelerate at acceleration_rpm_s (the temperature MPC's u)
std_msgs/Header header          # stamp = controller step time (sim time)
string source                   # node that sent it (lock-step bookkeeping, diagnostics)
uint64 sequence                 # per-source command counter, starts at 1
uint8 mode
float64 speed_rpm               # n target, 1/min (MODE_SPEED)
float64 acceleration_rpm_s      # u = dn/dt, 1/min/s (MODE_ACCELERATION)
