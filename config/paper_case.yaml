# The paper's case study (section IV.B) as a ROS 2 params file: one section per node,
# shared values under /**. Every parameter, its unit and its source is listed by
# `wfc params` and in the README; values not set here take the documented defaults.
/**:
  ros__parameters:
    dt_s: 0.1                 # [s] control step (paper IV.A)
    seed: 1                   # wind realisation
    kdf_pu_per_hz: 0.2        # [pu/Hz] droop K_df on each unit's rating (paper IV.B)
    control_mode: mppt        # local mode of every group: mppt | droop
    n_turbines: 50            # DFIGs per group (paper IV.A: 3 x 50 x 1.5 MW)
    per_turbine: false        # true: model each of the 150 DFIGs
    # The paper's Section II plant: the local MPPT law orders P_MPPT(omega_r) on the MPPT curve,
    # the converter makes P_e follow P_ref (eq. 8), and droop adds its offset to that order
    # (eq. 24). No torque PI loop on the generator speed. `speed_control: ge` (the default of
    # every other scenario) is GE's published speed controller instead (docs/results.md).
    speed_control: static     # the paper's Section II MPPT law
    # IEC normal turbulence scaled to I_ref 0.027 (class C is 0.12): an aggregated row of
    # 50 DFIGs averages most hub turbulence out. Set so that MPPT on this plant gives the
    # paper's rotor speed distortion (Table II: 2.25e-3 pu/s). The paper's Fig. 10 data are
    # not public.
    turbulence_ref: 0.027

grid:
  ros__parameters:
    group_ids: [1, 2, 3]
    duration_s: 10.0          # [s] (paper IV.B)
    load_step_pu: 0.05        # 5 % load step ...
    load_step_time_s: 0.5     # ... at 0.5 s (paper IV.B)
    wind_penetration: 0.53    # paper IV.A
    # The one grid value set to reproduce the paper's MPPT nadir (49.3 Hz; on this plant the
    # local-droop one too, 49.7 Hz): the hydro unit runs at 30 % of its rating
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

# The controller's nodes: the paper's SDMD (eq. 20) identifies each group (the default is the
# ARX: docs/results.md). With pre-run models (`wfc run`'s default) their kind sets the method.
identification:
  ros__parameters:
    method: paper
