# What the available-power bound costs (issue 14): the MPC with P_ref of each deloaded unit
# bounded by its published p_avail_pu (the default), by its converter limit p_max only, or by
# p_avail and, on the blocks whose requirement the reserve cannot deliver, p_max
# (p_avail_then_p_max: kinetic energy beyond the reserve, as local droop draws it), on the
# sustained campaign's 5 % and 10 % steps, paired by seed.
#   wfc campaign config/campaigns/headroom_bound.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  under_p_avail:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  under_p_max:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {p_ref_upper_bound: p_max}
    set: {load_step_pu: 0.05}
  under_p_avail_then_p_max:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {p_ref_upper_bound: p_avail_then_p_max}
    set: {load_step_pu: 0.05}
  large_p_avail:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
  large_p_avail_then_p_max:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    mpc: {p_ref_upper_bound: p_avail_then_p_max}
    set: {load_step_pu: 0.1}
compare:
  - [under_p_max, under_p_avail]
  - [under_p_avail_then_p_max, under_p_avail]
  - [large_p_avail_then_p_max, large_p_avail]
