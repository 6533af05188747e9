# Where the MPC bounds over-speed (wfc_ros.core.mpc omega_upper_bound): on every unit (eq. 27
# as printed) against nowhere, with a 10 % reserve, where every unit is deloaded (the default,
# deloaded_units, is then all_units). Development seeds, not the evaluation set:
#   wfc campaign config/campaigns/omega_upper_bound.yaml --seeds 5 --first-seed 2 --jobs 2 --out DIR
kdf_pu_per_hz: 0.2
policies: [mpc]
scenarios:
  under_all_units:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {omega_upper_bound: all_units}
    set: {load_step_pu: 0.05}
  under_none:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {omega_upper_bound: none}
    set: {load_step_pu: 0.05}
  over_all_units:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {omega_upper_bound: all_units}
    set: {load_step_pu: -0.05}
  over_none:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {omega_upper_bound: none}
    set: {load_step_pu: -0.05}
compare:
  - [under_all_units, under_none]
  - [over_all_units, over_none]
