# Status of the central MPC node for one control step, on /mpc/status (reliable, keep last 1000).

std_msgs/Header header           # stamp: sim time t_k of the step the P_ref commands are for
uint32 step                      # k
string policy                    # "mpc", "droop" or "mppt" (operator parameter `policy`)
float64 kdf_pu_per_hz            # droop gain in use, per unit of each unit's rating
float64 delta_f_hz               # f - f_ref used for this step
string solver_status             # OSQP status ("solved", ...), or "not solved"
uint32 iterations                # OSQP iterations
float64 solve_time_s             # wall time of the QP build + solve
float64 step_time_s              # wall time from the last input of step k to the P_ref publication
float64 objective                # OSQP objective value (NaN when not solved)
float64 droop_tracking_error_pu  # sum_i (w_i/W)(P_ref_i - P_MPPT_i) + K_df delta_f, farm pu
bool fallback                    # true: the droop allocation was published instead of the QP
string fallback_reason           # why (missing model, stale measurement, solver, time budget)
bool saturated                   # the P bounds could not deliver -K_df delta_f
uint32 units                     # units allocated (groups, or turbines in per-turbine mode)
# The objective's parts at the QP solution (NaN when not solved): eq. (22), the rotor-speed
# increments weighted by weight_omega; rho_move on P_ref moves; rho_dev on P_ref - P_MPPT; the
# rotor-speed bound slack penalties. They add up to the objective less its constant terms.
float64 cost_omega
float64 cost_move
float64 cost_dev
float64 cost_slack
# The models (added fields): the groups without a usable model this step, on their local droop
# share while the rest is optimised; the models the QP took and refused since start; and the
# latest refusal's reason ("" if none).
uint16[] groups_on_droop_share
uint32 models_accepted
uint32 models_rejected
string last_model_rejection
