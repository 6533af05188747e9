# The MPC's pre-run models (issue 15): fit_for_control's least squares of eq. (20) (paper), or
# the ARX on delays (arx: wfc_ros.core.arx, window and delays by holdout on each history), on
# the sustained campaign's I_ref 0.027 scenarios (paired by seed: the same winds and events).
# In-process only.
#   wfc campaign config/campaigns/fit_method_arx.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
# (seeds 2-6 are the development seeds.)
kdf_pu_per_hz: 0.2
policies: [mpc]
scenarios:
  paper_10s:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
  paper_10s_arx:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
    fit_method: arx
  underfrequency_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  underfrequency_120s_arx:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
    fit_method: arx
  overfrequency_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
  overfrequency_120s_arx:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
    fit_method: arx
  large_event_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
  large_event_120s_arx:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
    fit_method: arx
compare:
  - [paper_10s_arx, paper_10s]
  - [underfrequency_120s_arx, underfrequency_120s]
  - [overfrequency_120s_arx, overfrequency_120s]
  - [large_event_120s_arx, large_event_120s]
