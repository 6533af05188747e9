# The MPC on ARX models (fit_method arx) against the SDMD models, on the paper's case and on the
# mixed farm (group 3 of the NREL 5 MW), paired by seed; also the graph check:
#   wfc campaign config/campaigns/arx_check.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
#   wfc campaign config/campaigns/arx_check.yaml --seeds 1 --first-seed 7 [--graph] --out DIR
kdf_pu_per_hz: 0.2
policies: [mpc]
scenarios:
  paper_10s:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
  paper_10s_arx:
    file: config/paper_case.yaml
    set: {speed_control: ge}      # GE's speed controller, as every campaign
    fit_method: arx
  mixed:
    file: config/mixed_farm.yaml
  mixed_arx:
    file: config/mixed_farm.yaml
    fit_method: arx
compare:
  - [paper_10s_arx, paper_10s]
  - [mixed_arx, mixed]
