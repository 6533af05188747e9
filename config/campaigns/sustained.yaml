# Sustained primary frequency response (issue 14): the paper's farm, K_df 0.2, over seeds.
#   wfc campaign config/campaigns/sustained.yaml --seeds 20 --first-seed 7 --out DIR [--jobs 2] [--graph]
# (seeds 2-6 are the development seeds on which rho_dev was chosen: evaluate on others.)
# Each scenario is a scenario file and the values set on it (every plant node that has the
# parameter gets it). reserve_pu is held by the droop and MPC runs; MPPT runs without one.
# mpc: MPC parameters for the scenario (a unit that holds a reserve has the MPC's
# rho_dev_reserve, 30, chosen on development seeds 2-6: `wfc params`). fit_method: the MPC's
# pre-run models, paper (fit_for_control, the default)
# or multistep (refined by the multi-step fit; config/campaigns/fit_method.yaml compares them).
kdf_pu_per_hz: 0.2
policies: [mppt, droop, mpc]
scenarios:
  paper_10s:                      # the paper's case, as it is (no reserve)
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
  underfrequency_120s:            # 5 % load step, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05}
  overfrequency_120s:             # 5 % load drop, 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05}
  large_event_120s:               # a 10 % step against the 10 % reserve
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1}
  paper_10s_iec_a:                # each again at IEC class A turbulence (I_ref 0.16)
    file: config/paper_case.yaml
    set: {speed_control: ge, turbulence_ref: 0.16}
  underfrequency_120s_iec_a:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.05, turbulence_ref: 0.16}
  overfrequency_120s_iec_a:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: -0.05, turbulence_ref: 0.16}
  large_event_120s_iec_a:
    file: config/damped_grid.yaml
    reserve_pu: 0.1
    set: {load_step_pu: 0.1, turbulence_ref: 0.16}
