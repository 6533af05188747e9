# rho_baseline 0.5 (chosen on development seeds 2-6: experiments/baseline_pricing/README.md)
# against the paper's cost and local droop, on the evaluation seeds:
#   wfc campaign experiments/baseline_pricing/eval.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  mixed_rb0:
    file: config/mixed_farm.yaml
    set: &damped {gov_t1_s: 59.45, gov_t2_s: 7.125, gov_t3_s: 0.5, duration_s: 120.0}
    warmup_s: 60.0
    models: online
  mixed_rb0.5:
    file: config/mixed_farm.yaml
    set: *damped
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 0.5}
  paper_rb0.5:                    # the paper's farm (one make); its paper's-cost row is the online campaign's
    file: config/damped_grid.yaml
    warmup_s: 60.0
    models: online
    mpc: {rho_baseline: 0.5}
