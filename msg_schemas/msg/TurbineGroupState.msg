# Measurements of one turbine group, one message per control step.
# Published by each turbine group node on /farm/group_<id>/state (reliable, keep-last).
#
# A group holds n units. A unit is either the whole group aggregated (n = 1,
# turbines_per_unit = 50) or a single DFIG (n = 50, turbines_per_unit = 1).
# Every per-unit array below has length n. Powers are per unit of ONE UNIT's rating
# (rated_power_mw); rotor speeds are per unit of generator synchronous speed
# (rated rotor speed of the GE 1.5 MW machine: 1.2 pu).

uint8 MODE_MPPT = 0           # local MPPT, no frequency support
uint8 MODE_DROOP = 1          # local droop: P = P_MPPT - K_df * delta_f
uint8 MODE_CENTRAL = 2        # following a fresh central P_ref command

std_msgs/Header header        # stamp: (sim) time of the sample
uint16 group_id               # group index, 1-based
float64 rated_power_mw        # rating of one unit [MW]
uint16 turbines_per_unit      # DFIGs aggregated in one unit
float64 p_min_pu              # lowest P_ref a unit accepts [pu]
float64 p_max_pu              # highest P_ref a unit accepts [pu]
float64 omega_min_pu          # rotor speed below which the unit withdraws support [pu]
float64 omega_max_pu          # rotor speed limit [pu]

float64[] omega_r_pu          # rotor (turbine) speed [pu]
float64[] omega_g_pu          # generator speed [pu]
float64[] wind_speed_mps      # hub wind speed [m/s]
float64[] pitch_deg           # blade pitch angle [deg]
float64[] p_mech_pu           # aerodynamic power [pu]
float64[] p_e_pu              # electrical power at the sample instant [pu]
float64[] p_e_mean_pu         # mean electrical power over the last step [pu]
float64[] p_mppt_pu           # local MPPT power order at the sample instant [pu]
float64[] p_ref_pu            # power order applied during the last step [pu]
uint8[] mode                  # local mode in effect during the last step (MODE_*)
float64[] p_avail_pu          # available power: the MPPT steady state at the measured wind, filtered [pu]
float64[] p_deload_pu         # deloaded order (1 - reserve) * p_avail_pu; = p_avail_pu without a reserve [pu]

uint32 commands_rejected      # P_ref values that were NaN or infinite (not applied), since start
uint32 commands_clamped       # P_ref values outside [p_min_pu, p_max_pu] (clamped), since start
uint32 commands_stale         # steps that fell back to the local mode for want of a fresh command

float64 inertia_s             # inertia constant H of one unit, turbine and generator (H_R + H_G) [s]; 0: not known
