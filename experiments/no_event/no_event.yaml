# The grid's own wander under turbulence (issue 14): the sustained campaign's damped grid and
# 10 % reserve with no load event. settling_time_s then says how long the frequency stays
# within +/- 20 mHz of its quasi-steady state without any event to recover from: the floor
# under large_event_120s's settling (config/campaigns/sustained.yaml).
#   wfc campaign config/campaigns/no_event.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
kdf_pu_per_hz: 0.2
policies: [mppt, droop, mpc]
scenarios:
  no_event_120s:                  # no load event, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.0}
