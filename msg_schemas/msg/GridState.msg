# Grid measurement at the wind farm's point of connection, one per control step.
# Published by the grid node on /grid/state (reliable, keep-last).

std_msgs/Header header        # stamp: (sim) time of the sample; frame_id: unused

float64 frequency_hz          # measured system frequency f_e [Hz]
float64 f_ref_hz              # frequency reference f_ref [Hz]
float64 delta_f_hz            # f_e - f_ref [Hz] (eq. 25)
float64 rocof_hz_per_s        # rate of change of frequency over the last step [Hz/s]

float64 p_load_mw             # system load, frequency dependence included [MW]
float64 p_hydro_mw            # hydro unit mechanical power [MW]
float64 p_wind_mw             # wind farm electrical power used by the grid in the last step [MW]

uint32 step                   # control step index k (t = k * dt)
uint16[] groups_missing       # groups whose state did not arrive in time this step (their last power was held)
