# Diagnostics of one MPC step, published at every controller step.
std_msgs/Header header          # stamp = controller step time (sim time)
string controller               # "temperature" or "force"
bool active                     # the controller is commanding the machine
bool fallback                   # a safe move (hold) was sent instead of the optimum
string reason                   # why inactive / fallback, empty when nominal
float64 setpoint                # reference (degC or N)
float64 measurement             # filtered measurement used (degC or N)
float64 disturbance_estimate    # estimated output disturbance (degC or N)
float64 applied_input           # first move sent (1/min/s or mm)
float64 solve_time_ms           # wall time of the condensing and the QP solve(s), ms
string solver_status            # status text of the solver whose plan this is (DAQP, or OSQP as its fallback), or why no solver ran
int32 solver_status_val         # DAQP's exit flag (1 optimal), or OSQP's status value (1 solved) when the OSQP fallback solved the step; 0 when no solver ran
uint32 iterations               # solver iterations of the step (DAQP's plus the OSQP fallback's)
float64 cost                    # QP objective value
float64 step_s                  # controller step, s (spacing of the horizon arrays)
float64[] predicted_output      # predicted output over the prediction horizon
float64[] planned_input         # planned input over the prediction horizon
string setpoint_clamp_reason    # why the set-point in force was limited to the weld material's range, empty when not
float64 output_limit            # hard limit of the controlled output the MPC keeps below (T_F limit of the weld's material, degC; NaN = none)
string output_guard_reason     # why the model-free guard overrode the move (measured T_F within limit_guard_band_c of output_limit), empty when it did not
string profile                  # controller profile in force: "fpj" or "paper"
string model                    # the model file the controller predicts with, and its source line
