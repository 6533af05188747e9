# How far the identification node has got, on /identification/progress (reliable, keep last 1):
# every group's samples up to header.stamp are processed, and the newest model it published of
# each group. In lock-step runs the MPC takes a step once every model that is due by then is in
# (its wait_for_identification), so a run as fast as possible does not depend on how fast the
# identifier is.

std_msgs/Header header           # stamp: sim time of the newest sample processed for every group
uint16[] group_ids
int64[] newest_model_stamp_ns    # sim time of the newest model published per group; -1: none yet
