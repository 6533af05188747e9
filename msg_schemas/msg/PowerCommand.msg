# Active power reference for one turbine group, from the central wind farm controller.
# Subscribed by the group node on /farm/group_<id>/p_ref (reliable, keep-last 1).

std_msgs/Header header        # stamp: the (sim) time step the command is for
uint16 group_id               # must match the receiving group
float64[] p_ref_pu            # P_ref per unit [pu of one unit's rating]; length = units in the group
string source                 # who computed it: "<node>:<policy>", ":fallback" appended when the step fell back to the droop allocation (e.g. "mpc:mpc", "mpc:droop", "mpc:mpc:fallback")
