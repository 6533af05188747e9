# The paper's wind farm, scaled to 3 x 400 GE 1.5 MW DFIGs (1800 MW), on Kundur's two-area
# system simulated by ANDES (issue 17): 4 GENROU machines of 900 MVA with TGOV1 governors and
# EXDC2 exciters, from ANDES's case library (kundur/kundur_full.xlsx; the case's own line trip
# is switched off, so the generator trip below is the only event). The farm injects at bus 8,
# area 2's load bus, and displaces synchronous generation: every PV machine's dispatch is the
# case's times (load - farm) / the case's generation (andes_dispatch: displaced; 0.57-0.65 over
# seeds 2-26), the slack machine takes the rest, and the loads are the case's (2734 MW). The
# farm's output at t = 0 (875-1120 MW over those seeds) is then 32-40 % of the generation,
# and every machine stays above its TGOV1 VMIN (360 MW): the initialisation is clean.
# Machine 4 (GENROU idx 4, area 2, about 430 MW) is disconnected at 1 s.
# Needs ANDES: pip install -r requirements-andes.txt (make setup does).
/**:
  ros__parameters:
    dt_s: 0.1                 # [s] control step (paper IV.A)
    seed: 1                   # wind realisation
    kdf_pu_per_hz: 0.2        # [pu/Hz] droop K_df on each unit's rating (paper IV.B)
    f_ref_hz: 60.0            # [Hz] the case's
    control_mode: mppt        # local mode of every group: mppt | droop
    n_turbines: 400           # DFIGs per group: the farm is a third of the generation
    per_turbine: false        # true: model each DFIG
    turbulence_ref: 0.027     # as the paper case (config/paper_case.yaml)

grid:
  ros__parameters:
    group_ids: [1, 2, 3]
    duration_s: 20.0          # [s]
    grid_model: andes
    andes_case: kundur/kundur_full.xlsx
    andes_farm_bus: 8
    andes_load_scale: 1.0
    andes_dispatch: displaced
    andes_trip_generator: "4"
    andes_trip_time_s: 1.0
    load_step_pu: 0.0         # no load step: the trip is the event

turbine_group_1:
  ros__parameters:
    group_id: 1
    wind_mean_mps: 10.0       # [m/s] the paper case's three winds
turbine_group_2:
  ros__parameters:
    group_id: 2
    wind_mean_mps: 9.0
turbine_group_3:
  ros__parameters:
    group_id: 3
    wind_mean_mps: 8.0
