# SDMD (Koopman) model of one turbine group, eqs. (20)-(21) of the paper:
#   z_k+1 = A z_k + B u_k,  z = [omega_r_pu, observables...],  u = [p_ref_pu, wind_speed_mps]
# Published by the identification node on /farm/group_<id>/model, reliable, transient local,
# keep last 1: a late-joining MPC gets the latest model at once.

std_msgs/Header header           # stamp: sim time of the newest sample in the window
uint16 group_id
string observables               # observable set name: "paper" or "inverse"
string[] observable_exprs        # z[1:] as expressions of w = omega_r_pu, v = wind_speed_mps, a = alpha
float64 alpha                    # exponent of the exp observable
uint16 n_lift                    # 5
uint16 n_input                   # 2
float64[] a_matrix               # A, row-major n_lift x n_lift
float64[] b_matrix               # B, row-major n_lift x n_input
float64 dt_s                     # sample step of the model [s]
float64 residual_rms_pu          # one-step rotor-speed residual on the recent test samples [pu]
float64 recent_rmse_pu           # mean eq. (30) error of 100-step predictions on the test samples [pu]
uint32 window_samples            # sample pairs in the fitting window
float64 condition                # condition number of the column-scaled regressor Gram matrix
float64 spectral_radius          # max |eig(A)|
uint32 samples_rejected          # measurements rejected so far (non-finite, range, wind <= 0, stamps)
uint32 gaps                      # stream gaps that split the window
string method                    # how A and B were fitted: "paper" (eq. 20 least squares), "multistep" (prediction-error fit) or "arx" (below)
uint16 delays                    # method "arx" (an ARX on delays): L, with z = [omega_k..omega_k-L+1, v_k-1..v_k-L+1,
                                 #   P_ref,k-1..P_ref,k-L+1, 1] (observable_exprs name z[1:]), n_lift = 3 L - 1; 0 otherwise
