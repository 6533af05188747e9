"""The frequency source of bench_e2e.py: one process that publishes every group's state of
step k, then the grid's frequency sample of step k, at 10 Hz of wall time, and records the
CLOCK_MONOTONIC time of each frequency publication (system-wide, so comparable with the
receiver's).

    python bench/e2e_source.py PLAYBACK.npz OUT.json [--readers N]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main():
    import rclpy
    from rclpy.node import Node

    from msg_schemas.msg import GridState, TurbineGroupState
    from wfc_ros.node_util import QOS_DATA, to_time_msg

    ap = argparse.ArgumentParser()
    ap.add_argument("playback")
    ap.add_argument("out")
    ap.add_argument("--grid-readers", type=int, default=1, help="wait for this many /grid/state subscribers")
    ap.add_argument("--period-s", type=float, default=0.1)
    a = ap.parse_args()
    d = np.load(a.playback)
    gids = [int(g) for g in d["group_ids"]]
    n_steps = len(d["frequency_hz"])
    rclpy.init()
    node = Node("e2e_source")
    grid = node.create_publisher(GridState, "/grid/state", QOS_DATA)
    pubs = {g: node.create_publisher(TurbineGroupState, f"/farm/group_{g}/state", QOS_DATA) for g in gids}
    end = time.monotonic() + 120
    while grid.get_subscription_count() < a.grid_readers and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)

    def state(g, k):
        m = TurbineGroupState()
        m.header.stamp = to_time_msg(int(round(k * 1e8)))
        m.group_id = g
        m.rated_power_mw = float(d[f"g{g}_rating_mw"])
        m.turbines_per_unit = int(d[f"g{g}_turbines_per_unit"])
        m.p_min_pu, m.p_max_pu, m.omega_min_pu, m.omega_max_pu = (float(x) for x in d["limits"])
        for f in ("omega_r_pu", "omega_g_pu", "wind_speed_mps", "pitch_deg", "p_mech_pu", "p_e_pu",
                  "p_e_mean_pu", "p_mppt_pu", "p_ref_pu"):
            setattr(m, f, d[f"g{g}_{f}"][k].tolist())
        m.mode = [2] * len(m.omega_r_pu)
        return m

    sent = {}
    t_next = time.monotonic()
    for k in range(n_steps):
        for g in gids:
            pubs[g].publish(state(g, k))
        f = float(d["frequency_hz"][k])
        gm = GridState()
        gm.header.stamp = to_time_msg(int(round(k * 1e8)))
        gm.frequency_hz, gm.f_ref_hz, gm.delta_f_hz, gm.step = f, 50.0, f - 50.0, k
        sent[k] = time.monotonic_ns()
        grid.publish(gm)
        t_next += a.period_s
        while time.monotonic() < t_next:
            rclpy.spin_once(node, timeout_sec=max(0.0, t_next - time.monotonic()))
    Path(a.out).write_text(json.dumps(sent))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
