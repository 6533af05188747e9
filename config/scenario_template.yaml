# A new scenario: copy this file, change the values, and run it:
#   wfc run --policy mpc --scenario my_scenario.yaml --out DIR      (or wfc up my_scenario.yaml)
# It is a ROS 2 params file: values under /** go to every node that has them, a node's own
# section overrides them. `wfc params` lists every parameter with its unit, meaning and source;
# a value left out takes its default. A typo or an out-of-range value is refused with the file,
# the section and the parameter named, before anything starts.
/**:
  ros__parameters:
    dt_s: 0.1                 # [s] control step
    seed: 1                   # wind realisation
    kdf_pu_per_hz: 0.2        # [pu/Hz] droop K_df on each unit's rating
    n_turbines: 50            # DFIGs per group
    turbine_model: ge_1.5mw   # ge_1.5mw | nrel_5mw
    speed_control: ge         # ge (GE's speed controller) | static (the paper's Section II MPPT law)
    turbulence_ref: 0.12      # IEC class C (0.16 A, 0.14 B)

grid:
  ros__parameters:
    group_ids: [1, 2]
    duration_s: 30.0          # [s]
    load_step_pu: 0.05        # a 5 % load step ...
    load_step_time_s: 1.0     # ... at 1 s
    wind_penetration: 0.4     # the wind farm's share of the load at t = 0
    hydro_loading_pu: 0.3     # the hydro unit's dispatch over its rating (sizes the machine)

turbine_group_1:
  ros__parameters:
    wind_mean_mps: 9.0        # [m/s]
turbine_group_2:
  ros__parameters:
    wind_mean_mps: 7.5
