"""The plant of bench_e2e.py: one process that simulates the farm and grid in real time
(FarmSim, 10 Hz of wall time) and closes the loop through the graph: each step it
publishes every group's state of step k, then the frequency sample of step k, waits (up to
`--wait-s`) for every group's P_ref for step k and applies it. It records the
CLOCK_MONOTONIC time of each frequency publication (system-wide, so comparable with the
receiver's in another process).

    python bench/e2e_source.py OUT.json [--per-turbine] [--steps 100] [--seed 1]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main():
    import rclpy
    from rclpy.node import Node

    from msg_schemas.msg import GridState, PowerCommand, TurbineGroupState
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.scenarios import mpc_scenario
    from wfc_ros.ros.convert import from_time_msg, state_msg, to_time_msg
    from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DATA

    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--per-turbine", action="store_true")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--period-s", type=float, default=0.1)
    ap.add_argument("--wait-s", type=float, default=0.09, help="wall time to wait for the P_ref of a step")
    a = ap.parse_args()
    sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml",
                                    {"per_turbine": a.per_turbine, "duration_s": a.steps * 0.1,
                                     "seed": a.seed}), 0.2)
    sim = FarmSim(sc)
    gids = [p.group_id for p in sim.plants]
    rclpy.init()
    node = Node("e2e_plant")
    grid = node.create_publisher(GridState, "/grid/state", QOS_DATA)
    pubs = {g: node.create_publisher(TurbineGroupState, f"/farm/group_{g}/state", QOS_DATA) for g in gids}
    cmds: dict = {}
    for g in gids:
        node.create_subscription(PowerCommand, f"/farm/group_{g}/p_ref",
                                 lambda m, g=g: cmds.setdefault(round(from_time_msg(m.header.stamp) / 1e8), {})
                                 .__setitem__(g, np.array(m.p_ref_pu)), QOS_COMMAND)
    end = time.monotonic() + 120
    while grid.get_subscription_count() < 1 and time.monotonic() < end:  # the MPC joined the tick
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)

    def state(p, k):
        g = sim.log.groups[p.group_id]
        return state_msg(p, {f: g[f][-1] for f in g}, int(round(k * 1e8)))

    sent, late = {}, 0
    t_next = time.monotonic()
    for k in range(a.steps):
        for p in sim.plants:
            pubs[p.group_id].publish(state(p, k))
        gm = GridState()
        gm.header.stamp = to_time_msg(int(round(k * 1e8)))
        gm.frequency_hz, gm.f_ref_hz, gm.delta_f_hz, gm.step = (sim.grid.frequency_hz, sim.grid.v["f_ref_hz"],
                                                                 sim.grid.delta_f_hz, k)
        sent[k] = time.monotonic_ns()
        grid.publish(gm)
        t_wait = time.monotonic() + a.wait_s
        while len(cmds.get(k, {})) < len(gids) and time.monotonic() < t_wait:
            rclpy.spin_once(node, timeout_sec=max(0.0, t_wait - time.monotonic()))  # blocks: no busy wait
        late += len(cmds.get(k, {})) < len(gids)
        sim.step(cmds.pop(k, None))   # a missing command: the groups' local fallback
        t_next += a.period_s
        while time.monotonic() < t_next:
            rclpy.spin_once(node, timeout_sec=max(0.0, t_next - time.monotonic()))
    Path(a.out).write_text(json.dumps({"sent": sent, "late": late}))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
