# The paper's farm on a grid that behaves over minutes: the paper's case study
# (config/paper_case.yaml) with the hydro governor tuned by Kundur's rules and a 120 s window.
# Every parameter, its unit and its source is listed by `wfc params`.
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
    duration_s: 120.0         # [s] long enough to settle
    # IEEEG2 as a hydro governor with transient droop compensation, tuned by Kundur's rules
    # (Power System Stability and Control, 1994, sec. 9.1.5, eqs. 9.35-9.36) from the water
    # starting time T_W = gov_t4_s = 1.5 s and the mechanical starting time T_M = 2H = 8 s:
    #   R_T = [2.3 - 0.15 (T_W - 1)] T_W / T_M = 0.417,  T_R = [5 - 0.5 (T_W - 1)] T_W = 7.125 s;
    # with R_p = 1 / gov_k = 0.05: lead T2 = T_R, lag T1 = T_R R_T / R_p. The gate servo T3 is
    # 0.5 s (the default 1 s is slower than a tuned governor's servo and leaves the ringing).
    gov_t1_s: 59.45
    gov_t2_s: 7.125
    gov_t3_s: 0.5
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
