# What the support adds to the rotors' distortion, beyond holding the reserve (issue 14): the
# reserve held with no support (policy reserve), local droop and the MPC from it, on the
# sustained campaign's 5 % step and drop (the same runs as config/campaigns/sustained.yaml).
#   wfc campaign config/campaigns/reserve_floor.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
kdf_pu_per_hz: 0.2
policies: [reserve, droop, mpc]
scenarios:
  underfrequency_120s:            # 5 % load step, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  overfrequency_120s:             # 5 % load drop, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
