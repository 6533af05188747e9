# The available-power estimate (issue 14): each unit's P_avail(v) from its power curve (the MPPT
# steady state, the default) or from cp_max (the most the rotor converts at zero pitch within
# its speed range, capped at rated), with the MPC's P_ref bounded by the published p_avail_pu in
# both. The reserve is the same share of each estimate.
#   wfc campaign config/campaigns/available_power.yaml --seeds 5 --first-seed 2 --jobs 2 --out DIR    (development)
#   wfc campaign config/campaigns/available_power.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR   (evaluation)
kdf_pu_per_hz: 0.2
policies: [mppt, droop, mpc]
scenarios:
  under_power_curve:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  under_cp_max:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05, p_avail_estimate: cp_max}
  large_power_curve:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
  large_cp_max:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1, p_avail_estimate: cp_max}
compare:
  - [under_cp_max, under_power_curve]
  - [large_cp_max, large_power_curve]
