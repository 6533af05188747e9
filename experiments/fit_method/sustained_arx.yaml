# The sustained campaign's reserve scenarios (issue 14) with the MPC on ARX models (issue 15:
# fit_method arx, the ARX on delays of omega, v and P_ref, in its state-space form; in-process
# only), against local droop with the same reserve, paired by seed.
#   wfc campaign config/campaigns/sustained_arx.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
# A unit that holds a reserve has the MPC's rho_dev_reserve (30, chosen for the paper's models).
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  underfrequency_120s:            # 5 % load step, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
    fit_method: arx
  overfrequency_120s:             # 5 % load drop, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
    fit_method: arx
  large_event_120s:               # a 10 % step against the 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
    fit_method: arx
