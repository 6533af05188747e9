# Where a central controller pays (issue 33): Horns Rev 1, 80 GE 1.5 MW turbines modelled one by
# one, each at the mean wind FLORIS gives it in the farm's wakes (config/horns_rev_*.yaml, `wfc
# wake`), on the paper's SFR grid, K_df 0.3, 60 s after the event. Against the MPC: MPPT, local
# droop, the adaptive local droops of the literature (droop_underspeed: GE-style under-speed
# protection; droop_variable: the gain by the available power, the paper's ref. [9]; droop_ke: the
# gain by the kinetic energy above omega_min, ref. [10]) and the central allocation in the order
# of available power (available_power_order, ref. [11]).
#   wfc campaign config/campaigns/coordination.yaml --seeds 20 --first-seed 7 --out DIR --jobs 2
# Seeds 1-6 are development seeds (the MPC's underspeed_band_pu was looked at on seed 1): evaluate
# on others.
kdf_pu_per_hz: 0.3
policies: [mppt, droop, droop_underspeed, droop_variable, droop_ke, available_power_order, mpc]
scenarios:
  waked_5pct:                   # wind from the west at 8 m/s: the waked columns at 6.4-6.5 m/s, near omega_min
    file: config/horns_rev_270_8mps.yaml
    set: {load_step_pu: 0.05}
  waked_10pct:                  # the same farm, a 10 % event
    file: config/horns_rev_270_8mps.yaml
    set: {load_step_pu: 0.10}
  waked_reserve_5pct:           # with a 10 % reserve: each turbine's headroom follows its wake
    file: config/horns_rev_270_8mps.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  diagonal_10pct:               # wind from 222 deg at 8 m/s: shallower wakes (6.8-7.1 m/s)
    file: config/horns_rev_222_8mps.yaml
    set: {load_step_pu: 0.10}
