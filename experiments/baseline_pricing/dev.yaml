# rho_baseline on development seeds 2-6 (experiments/baseline_pricing/README.md):
#   wfc campaign experiments/baseline_pricing/dev.yaml --seeds 5 --first-seed 2 --jobs 2 --out DIR
# The online campaign's mixed farm (config/campaigns/online.yaml), the MPC's cost with the
# farm's predicted loss of its own MPPT orders weighted by rho_baseline.
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  mixed_rb0:
    file: config/mixed_farm.yaml
    set: &damped {gov_t1_s: 59.45, gov_t2_s: 7.125, gov_t3_s: 0.5, duration_s: 120.0}
    warmup_s: 60.0
    models: online
  mixed_rb0.1:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 0.1}
  mixed_rb0.3:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 0.3}
  mixed_rb0.5:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 0.5}
  mixed_rb1:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 1.0}
  mixed_rb2:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 2.0}
  mixed_rb10:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 10.0}
