# A small campaign for the tests: one short event, two seeds, a short pre-run history.
kdf_pu_per_hz: 0.2
history_s: 120
policies: [mppt, droop, mpc]
scenarios:
  under_15s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05, duration_s: 15.0}
