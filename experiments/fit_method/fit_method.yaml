# The MPC's pre-run models (issue 15): fit_for_control's least squares of eq. (20) (paper), or
# refined by the multi-step fit (multistep), on the sustained campaign's I_ref 0.027 scenarios
# (paired by seed: the same winds and events).
#   wfc campaign config/campaigns/fit_method.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
# (seeds 2-6 are the development seeds.)
kdf_pu_per_hz: 0.2
policies: [mpc]
scenarios:
  paper_10s:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
  paper_10s_multistep:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
    fit_method: multistep
  underfrequency_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  underfrequency_120s_multistep:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
    fit_method: multistep
  overfrequency_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
  overfrequency_120s_multistep:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
    fit_method: multistep
  large_event_120s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
  large_event_120s_multistep:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
    fit_method: multistep
compare:
  - [paper_10s_multistep, paper_10s]
  - [underfrequency_120s_multistep, underfrequency_120s]
  - [overfrequency_120s_multistep, overfrequency_120s]
  - [large_event_120s_multistep, large_event_120s]
