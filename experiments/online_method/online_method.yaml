# Which identification method the controller runs on online (issue 32), on development seeds:
#   wfc campaign experiments/online_method/online_method.yaml --seeds 5 --first-seed 2 --out DIR
# The paper's farm on GE's speed controller and the mixed farm (group 3 NREL 5 MW), both on
# the damped grid (config/damped_grid.yaml: a grid that behaves over minutes; the paper's
# 10 s grid wanders by 0.3 Hz over a minute of turbulence alone), a 60 s warm-up before the
# 5 % load step and 120 s after it. The MPC on online models only (SDMD, the paper's method,
# or the ARX), on pre-run models (refined online), and local droop.
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  paper_ge_prerun:
    file: config/damped_grid.yaml
    warmup_s: 60.0
  paper_ge_online_sdmd:
    file: config/damped_grid.yaml
    warmup_s: 60.0
    models: online
    identification: {method: paper}
  paper_ge_online_arx:
    file: config/damped_grid.yaml
    warmup_s: 60.0
    models: online
    identification: {method: arx}
  mixed_prerun:
    file: config/mixed_farm.yaml
    set: &damped {gov_t1_s: 59.45, gov_t2_s: 7.125, gov_t3_s: 0.5, duration_s: 120.0}
    warmup_s: 60.0
  mixed_online_sdmd:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    identification: {method: paper}
  mixed_online_arx:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    identification: {method: arx}
compare:
  - [paper_ge_online_arx, paper_ge_prerun]
  - [paper_ge_online_sdmd, paper_ge_prerun]
  - [mixed_online_arx, mixed_prerun]
  - [mixed_online_sdmd, mixed_prerun]
