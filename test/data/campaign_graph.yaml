# The campaign through the ROS graph, smallest: one short event, local droop and the MPC.
kdf_pu_per_hz: 0.2
history_s: 120
policies: [droop, mpc]
scenarios:
  under_3s:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05, duration_s: 3.0}
  under_3s_arx:                   # the MPC on ARX models: the identification node publishes them
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05, duration_s: 3.0}
    fit_method: arx
