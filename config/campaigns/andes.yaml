# The controller against grids the project did not write (issue 17): ANDES's IEEE 14-bus case
# (5 % load step) and Kundur's two-area system (machine 4 tripped: 700 MW in the case, about 430 MW
# with the farm displacing the machines), each beside its
# one-machine equivalent (grid_model andes_sfr: the case's aggregate inertia and TGOV1
# governor, sim_nodes.grid_andes.sfr_equivalent), compared paired by seed.
#   wfc campaign config/campaigns/andes.yaml --seeds 20 --first-seed 7 --jobs 2 --out DIR
# No parameter is retuned for these grids: the MPC runs with its defaults, as on the paper case.
kdf_pu_per_hz: 0.2
policies: [mppt, droop, mpc]
scenarios:
  ieee14_load_step:
    file: config/ieee14_andes.yaml
    set: {duration_s: 30.0}
  ieee14_sfr_equivalent:
    file: config/ieee14_andes.yaml
    set: {duration_s: 30.0, grid_model: andes_sfr}
  kundur_generator_trip:
    file: config/kundur_andes.yaml
    set: {duration_s: 30.0}
  kundur_sfr_equivalent:
    file: config/kundur_andes.yaml
    set: {duration_s: 30.0, grid_model: andes_sfr}
compare:
  - [ieee14_load_step, ieee14_sfr_equivalent]
  - [kundur_generator_trip, kundur_sfr_equivalent]
