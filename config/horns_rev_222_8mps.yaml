# horns_rev_1, wind from 222 deg at 8 m/s (ambient turbulence 0.06), grid of config/paper_case.yaml
# Layout horns_rev_1 (config/layouts/horns_rev_1.yaml): 80 GE 1.5 MW turbines in 10 groups, one
# per column of 8, numbered from the west, each turbine modelled (per_turbine). Each
# turbine's mean wind is the wake model's, recorded here by `wfc wake` so that a run does not
# need it:
#   {"wake_model": "FLORIS defaults (gch: Gauss-curl hybrid velocity deficit, Crespo-Hernandez added turbulence)", "floris_version": "4.7", "direction_deg": 222.0, "speed_mps": 8.0, "turbulence_intensity_ambient": 0.06}
# The project's turbulence goes on top of each mean (turbulence_ref); wake advection and
# meandering are left out (wfc_ros/tools/wake.py).
/**:
  ros__parameters: {dt_s: 0.1, seed: 1, kdf_pu_per_hz: 0.3, control_mode: mppt, per_turbine: true, turbulence_ref: 0.041}
grid:
  ros__parameters:
    duration_s: 60.0
    load_step_pu: 0.05
    load_step_time_s: 0.5
    wind_penetration: 0.53
    hydro_loading_pu: 0.3
    group_ids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
turbine_group_1:
  ros__parameters:
    group_id: 1
    n_turbines: 8
    wind_mean_mps: 7.9899
    wind_means_mps: [7.9899, 7.9899, 7.9899, 7.9899, 7.9899, 7.9899, 7.9899, 7.9899]
turbine_group_2:
  ros__parameters:
    group_id: 2
    n_turbines: 8
    wind_mean_mps: 6.9939
    wind_means_mps: [6.8516, 6.855, 6.8515, 6.8465, 6.8514, 6.8546, 6.8506, 7.9899]
turbine_group_3:
  ros__parameters:
    group_id: 3
    n_turbines: 8
    wind_mean_mps: 7.0666
    wind_means_mps: [6.9491, 6.9511, 6.9477, 6.9441, 6.9488, 6.9504, 6.8515, 7.9899]
turbine_group_4:
  ros__parameters:
    group_id: 4
    n_turbines: 8
    wind_mean_mps: 7.0744
    wind_means_mps: [6.9613, 6.9634, 6.9604, 6.9566, 6.9608, 6.9509, 6.8517, 7.9899]
turbine_group_5:
  ros__parameters:
    group_id: 5
    n_turbines: 8
    wind_mean_mps: 7.0757
    wind_means_mps: [6.9637, 6.9659, 6.9629, 6.9589, 6.9612, 6.9511, 6.8518, 7.9899]
turbine_group_6:
  ros__parameters:
    group_id: 6
    n_turbines: 8
    wind_mean_mps: 7.0761
    wind_means_mps: [6.9647, 6.967, 6.9637, 6.9592, 6.9613, 6.9512, 6.8519, 7.9899]
turbine_group_7:
  ros__parameters:
    group_id: 7
    n_turbines: 8
    wind_mean_mps: 7.0763
    wind_means_mps: [6.9654, 6.9676, 6.964, 6.9593, 6.9614, 6.9513, 6.8519, 7.9899]
turbine_group_8:
  ros__parameters:
    group_id: 8
    n_turbines: 8
    wind_mean_mps: 7.0765
    wind_means_mps: [6.9659, 6.9679, 6.9641, 6.9594, 6.9614, 6.9513, 6.852, 7.9899]
turbine_group_9:
  ros__parameters:
    group_id: 9
    n_turbines: 8
    wind_mean_mps: 7.0765
    wind_means_mps: [6.9661, 6.9679, 6.9641, 6.9594, 6.9615, 6.9513, 6.852, 7.9899]
turbine_group_10:
  ros__parameters:
    group_id: 10
    n_turbines: 8
    wind_mean_mps: 7.0765
    wind_means_mps: [6.9661, 6.9679, 6.9641, 6.9594, 6.9615, 6.9513, 6.852, 7.9899]
