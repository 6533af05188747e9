# A mixed farm: the paper's case (config/paper_case.yaml) with group 3 made of the second
# turbine make, the NREL 5 MW reference turbine (turbine_model: nrel_5mw: its Cp table from
# NREL ROSCO and its baseline torque and pitch controllers, NREL/TP-500-38060). Group 3 keeps
# the paper group's 75 MW: 15 x 5 MW. Identification and the MPC run on it unchanged.
/**:
  ros__parameters:
    dt_s: 0.1                 # [s] control step (paper IV.A)
    seed: 1                   # wind realisation
    kdf_pu_per_hz: 0.2        # [pu/Hz] droop K_df on each unit's rating (paper IV.B)
    control_mode: mppt        # local mode of every group: mppt | droop
    n_turbines: 50            # DFIGs per group (paper IV.A: 3 x 50 x 1.5 MW)
    per_turbine: false        # true: model each of the 150 DFIGs
    # IEC normal turbulence scaled to I_ref 0.027 (class C is 0.12): an aggregated row of
    # 50 DFIGs averages most hub turbulence out. Set so that MPPT on the static MPPT map gave
    # the paper's rotor speed distortion (Table II: 2.25e-3 pu/s); with GE's speed
    # controller it gives less (docs/results.md). The paper's Fig. 10 data are not public.
    turbulence_ref: 0.027

grid:
  ros__parameters:
    group_ids: [1, 2, 3]
    duration_s: 10.0          # [s] (paper IV.B)
    load_step_pu: 0.05        # 5 % load step ...
    load_step_time_s: 0.5     # ... at 0.5 s (paper IV.B)
    wind_penetration: 0.53    # paper IV.A
    # The one grid value set to reproduce the paper's MPPT nadir (49.3 Hz; with the static
    # MPPT map the local-droop one too, 49.7 Hz): the hydro unit runs at 30 % of its rating
    # (a hydro-dominated grid, rating about 2.4x its dispatch). Governor, inertia and load damping are the
    # OpenIPSL IEEEG2 / Anderson-Mirheydar defaults.
    hydro_loading_pu: 0.3

turbine_group_1:
  ros__parameters:
    group_id: 1
    wind_mean_mps: 10.0       # [m/s] three different winds, as in the paper's Fig. 10
turbine_group_2:
  ros__parameters:
    group_id: 2
    wind_mean_mps: 9.0
turbine_group_3:
  ros__parameters:
    group_id: 3
    wind_mean_mps: 8.0
    turbine_model: nrel_5mw   # the make's own parameters replace the GE defaults not set here
    n_turbines: 15
    turbine_rating_mw: 5.0
