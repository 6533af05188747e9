# Online models only (issue 32): the MPC runs on what the identification node learns, from
# nothing, against local droop on the same winds and against the MPC on pre-run models.
#   wfc campaign config/campaigns/online.yaml --seeds 20 --first-seed 7 --out DIR [--jobs 2] [--graph]
# (seeds 2-6 are the development seeds: the identification's default method, the ARX, was
# chosen on them, experiments/online_method.) Both farms on the damped grid
# (config/damped_grid.yaml: it behaves over minutes; the paper's 10 s grid wanders by 0.3 Hz
# over a minute of turbulence alone), a 60 s warm-up before the 5 % load step, 120 s after it.
# The third scenario of the issue, a plant over plain DDS, is experiments/external_plant.
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  paper_farm_online:              # the paper's farm, GE's speed controller
    file: config/damped_grid.yaml
    warmup_s: 60.0
    models: online
  paper_farm_pre_run:             # the same, on pre-run models (refined online)
    file: config/damped_grid.yaml
    warmup_s: 60.0
  mixed_farm_online:              # group 3 of NREL 5 MW turbines (their own controllers)
    file: config/mixed_farm.yaml
    set: &damped {gov_t1_s: 59.45, gov_t2_s: 7.125, gov_t3_s: 0.5, duration_s: 120.0}
    warmup_s: 60.0
    models: online
  mixed_farm_pre_run:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
compare:
  - [paper_farm_online, paper_farm_pre_run]
  - [mixed_farm_online, mixed_farm_pre_run]
