# horns_rev_1, wind from 270 deg at 10 m/s (ambient turbulence 0.06), grid of config/paper_case.yaml
# Layout horns_rev_1 (config/layouts/horns_rev_1.yaml): 80 GE 1.5 MW turbines in 10 groups, one
# per column of 8, numbered from the west, each turbine modelled (per_turbine). Each
# turbine's mean wind is the wake model's, recorded here by `wfc wake` so that a run does not
# need it:
#   {"wake_model": "FLORIS defaults (gch: Gauss-curl hybrid velocity deficit, Crespo-Hernandez added turbulence)", "floris_version": "4.7", "direction_deg": 270.0, "speed_mps": 10.0, "turbulence_intensity_ambient": 0.06}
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
    wind_mean_mps: 9.9874
    wind_means_mps: [9.9874, 9.9874, 9.9874, 9.9874, 9.9874, 9.9874, 9.9874, 9.9874]
turbine_group_2:
  ros__parameters:
    group_id: 2
    n_turbines: 8
    wind_mean_mps: 8.0445
    wind_means_mps: [8.0444, 8.0445, 8.0445, 8.0445, 8.0445, 8.0445, 8.0445, 8.0445]
turbine_group_3:
  ros__parameters:
    group_id: 3
    n_turbines: 8
    wind_mean_mps: 8.1671
    wind_means_mps: [8.1669, 8.1671, 8.1671, 8.1672, 8.1672, 8.1672, 8.1671, 8.1671]
turbine_group_4:
  ros__parameters:
    group_id: 4
    n_turbines: 8
    wind_mean_mps: 8.188
    wind_means_mps: [8.1876, 8.188, 8.1881, 8.1881, 8.1881, 8.1881, 8.1881, 8.1879]
turbine_group_5:
  ros__parameters:
    group_id: 5
    n_turbines: 8
    wind_mean_mps: 8.1937
    wind_means_mps: [8.1932, 8.1937, 8.1938, 8.1939, 8.1939, 8.1939, 8.1938, 8.1936]
turbine_group_6:
  ros__parameters:
    group_id: 6
    n_turbines: 8
    wind_mean_mps: 8.1958
    wind_means_mps: [8.1952, 8.1958, 8.196, 8.196, 8.196, 8.196, 8.1959, 8.1956]
turbine_group_7:
  ros__parameters:
    group_id: 7
    n_turbines: 8
    wind_mean_mps: 8.197
    wind_means_mps: [8.1964, 8.1971, 8.1972, 8.1973, 8.1973, 8.1972, 8.1972, 8.1968]
turbine_group_8:
  ros__parameters:
    group_id: 8
    n_turbines: 8
    wind_mean_mps: 8.1981
    wind_means_mps: [8.1973, 8.1981, 8.1983, 8.1984, 8.1984, 8.1983, 8.1982, 8.1978]
turbine_group_9:
  ros__parameters:
    group_id: 9
    n_turbines: 8
    wind_mean_mps: 8.1991
    wind_means_mps: [8.1982, 8.1991, 8.1993, 8.1994, 8.1994, 8.1994, 8.1992, 8.1987]
turbine_group_10:
  ros__parameters:
    group_id: 10
    n_turbines: 8
    wind_mean_mps: 8.2001
    wind_means_mps: [8.1991, 8.2001, 8.2004, 8.2004, 8.2004, 8.2004, 8.2002, 8.1997]
