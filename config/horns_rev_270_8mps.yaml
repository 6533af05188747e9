# horns_rev_1, wind from 270 deg at 8 m/s (ambient turbulence 0.06), grid of config/paper_case.yaml
# Layout horns_rev_1 (config/layouts/horns_rev_1.yaml): 80 GE 1.5 MW turbines in 10 groups, one
# per column of 8, numbered from the west, each turbine modelled (per_turbine). Each
# turbine's mean wind is the wake model's, recorded here by `wfc wake` so that a run does not
# need it:
#   {"wake_model": "FLORIS defaults (gch: Gauss-curl hybrid velocity deficit, Crespo-Hernandez added turbulence)", "floris_version": "4.7", "direction_deg": 270.0, "speed_mps": 8.0, "turbulence_intensity_ambient": 0.06}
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
    wind_mean_mps: 6.4399
    wind_means_mps: [6.4398, 6.4399, 6.4399, 6.4399, 6.4399, 6.4399, 6.4399, 6.4399]
turbine_group_3:
  ros__parameters:
    group_id: 3
    n_turbines: 8
    wind_mean_mps: 6.5361
    wind_means_mps: [6.5359, 6.5361, 6.5361, 6.5361, 6.5362, 6.5362, 6.5361, 6.5361]
turbine_group_4:
  ros__parameters:
    group_id: 4
    n_turbines: 8
    wind_mean_mps: 6.5553
    wind_means_mps: [6.555, 6.5553, 6.5553, 6.5554, 6.5554, 6.5554, 6.5553, 6.5552]
turbine_group_5:
  ros__parameters:
    group_id: 5
    n_turbines: 8
    wind_mean_mps: 6.5593
    wind_means_mps: [6.559, 6.5594, 6.5594, 6.5595, 6.5595, 6.5595, 6.5594, 6.5592]
turbine_group_6:
  ros__parameters:
    group_id: 6
    n_turbines: 8
    wind_mean_mps: 6.5608
    wind_means_mps: [6.5603, 6.5608, 6.5609, 6.561, 6.561, 6.5609, 6.5609, 6.5606]
turbine_group_7:
  ros__parameters:
    group_id: 7
    n_turbines: 8
    wind_mean_mps: 6.5617
    wind_means_mps: [6.5612, 6.5617, 6.5619, 6.5619, 6.5619, 6.5619, 6.5618, 6.5615]
turbine_group_8:
  ros__parameters:
    group_id: 8
    n_turbines: 8
    wind_mean_mps: 6.5625
    wind_means_mps: [6.5619, 6.5625, 6.5627, 6.5627, 6.5627, 6.5627, 6.5626, 6.5623]
turbine_group_9:
  ros__parameters:
    group_id: 9
    n_turbines: 8
    wind_mean_mps: 6.5633
    wind_means_mps: [6.5626, 6.5633, 6.5635, 6.5635, 6.5635, 6.5635, 6.5634, 6.563]
turbine_group_10:
  ros__parameters:
    group_id: 10
    n_turbines: 8
    wind_mean_mps: 6.5641
    wind_means_mps: [6.5633, 6.5641, 6.5643, 6.5644, 6.5644, 6.5643, 6.5642, 6.5638]
