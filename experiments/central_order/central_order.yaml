# How a unit applies a central P_ref within its step (issue 17; sim_nodes.dfig central_order):
# hold against follow_mppt (the default), local droop and the MPC, on Kundur's trip and the
# paper's case, paired by seed. Development seeds, not the evaluation set:
#   wfc campaign config/campaigns/central_order.yaml --seeds 20 --first-seed 27 --jobs 2 --out DIR   # 9 min here
kdf_pu_per_hz: 0.2
policies: [droop, mpc]
scenarios:
  kundur_hold:
    file: config/kundur_andes.yaml
    set: {duration_s: 30.0, central_order: hold}
  kundur_follow:
    file: config/kundur_andes.yaml
    set: {duration_s: 30.0, central_order: follow_mppt}
  paper_hold:
    file: config/paper_case.yaml
    set: {speed_control: ge, duration_s: 30.0, central_order: hold}
  paper_follow:
    file: config/paper_case.yaml
    set: {speed_control: ge, duration_s: 30.0, central_order: follow_mppt}
compare:
  - [kundur_follow, kundur_hold]
  - [paper_follow, paper_hold]
