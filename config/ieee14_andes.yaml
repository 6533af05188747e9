# The paper's wind farm (3 x 50 GE 1.5 MW DFIGs) on the IEEE 14-bus system, simulated by ANDES
# (issue 17): 5 GENROU machines with TGOV1 governors and their exciters, from ANDES's case
# library. The farm injects at bus 14; the loads are 1.5 x the case's (335 MW), so that the
# farm's 117 MW at t = 0 is 34 % of the generation while the synchronous units keep their
# dispatch (initialisation clean: no governor at a limit). A 5 % load step at 0.5 s.
# Needs ANDES: pip install -r requirements-andes.txt (make setup does).
/**:
  ros__parameters:
    dt_s: 0.1                 # [s] control step (paper IV.A)
    seed: 1                   # wind realisation
    kdf_pu_per_hz: 0.2        # [pu/Hz] droop K_df on each unit's rating (paper IV.B)
    f_ref_hz: 60.0            # [Hz] the IEEE 14-bus system's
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
    duration_s: 10.0          # [s]
    grid_model: andes
    andes_case: ieee14/ieee14_full.xlsx
    andes_farm_bus: 14
    andes_load_scale: 1.5
    load_step_pu: 0.05        # 5 % of the (scaled) load ...
    load_step_time_s: 0.5     # ... at 0.5 s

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
