# Plunge-depth command for the z axis. The machine clamps depth and rate to its limits
# (counted in WeldStatus) and ignores non-finite values (counted too).
std_msgs/Header header          # stamp = controller step time (sim time)
string source                   # node that sent it
uint64 sequence                 # per-source command counter, starts at 1
float64 depth_mm                # E_t target, mm below the sheet surface
