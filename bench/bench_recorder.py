"""Recorder throughput: messages published in a burst vs. messages in the bag.

    .venv/bin/python bench/bench_recorder.py [--rates 2000 5000 10000] [--seconds 5]

A publisher in this process sends TurbineGroupState messages (50 turbines each, about 4 kB,
like a per-turbine group) on 3 topics at the given total rate; the recorder node runs as its
own process. Printed per rate: published, recorded, lost, achieved publish rate, bag size, and
the recorder's own loss report. Goal (issue 5): at least 2000 messages/s without loss.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from wfc_ros.ros.bag import read_bag  # noqa: E402
from wfc_ros.tools.graph import NODE_MODULES, Children, node_command  # noqa: E402
from wfc_ros.ros.params_file import write_params_file  # noqa: E402


def burst(rate, seconds, d: Path):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from msg_schemas.msg import TurbineGroupState
    from wfc_ros.ros.convert import to_time_msg
    from wfc_ros.ros.node_util import QOS_DATA

    bag = d / f"bag_{rate}"
    pf = d / f"rec_{rate}.yaml"
    write_params_file(pf, {"recorder": {"bag_path": str(bag), "topic_regex": "^/burst/"}})
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("burst", context=ctx)
    pubs = [node.create_publisher(TurbineGroupState, f"/burst/g{g}", QOS_DATA) for g in range(3)]
    with Children(d / f"logs_{rate}") as ch:
        ch.start("recorder", node_command(NODE_MODULES["recorder"], str(pf), "recorder"))
        t0 = time.monotonic()
        while any(p.get_subscription_count() == 0 for p in pubs):
            if time.monotonic() - t0 > 30:
                raise TimeoutError("recorder did not subscribe")
            time.sleep(0.05)
        time.sleep(0.5)
        m = TurbineGroupState()
        n = 50
        for f in ("omega_r_pu", "omega_g_pu", "wind_speed_mps", "pitch_deg", "p_mech_pu", "p_e_pu",
                  "p_e_mean_pu", "p_mppt_pu", "p_ref_pu"):
            setattr(m, f, [1.0] * n)
        m.mode = [0] * n
        total = int(rate * seconds)
        t0 = time.perf_counter()
        for i in range(total):
            m.header.stamp = to_time_msg(i)
            m.group_id = i % 3
            pubs[i % 3].publish(m)
            target = t0 + (i + 1) / rate
            while time.perf_counter() < target:
                pass
        achieved = total / (time.perf_counter() - t0)
        time.sleep(1.5)  # let the recorder drain
        ch.stop()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    b = read_bag(bag)
    got = len(b.messages)
    lost_report = (b.metadata or {}).get("rosbag2_bagfile_information", {}).get("custom_data", {}).get("messages_lost", "?")
    size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
    return total, got, achieved, size, lost_report


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=int, nargs="+", default=[2000, 5000, 10000])
    ap.add_argument("--seconds", type=float, default=5.0)
    a = ap.parse_args()
    print("| target rate (msg/s) | achieved publish rate | published | recorded | lost | recorder's loss report | bag size (MB) |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for rate in a.rates:
            total, got, achieved, size, rep = burst(rate, a.seconds, Path(d))
            print(f"| {rate} | {achieved:.0f} | {total} | {got} | {total - got} | {rep} | {size / 1e6:.2f} |")


if __name__ == "__main__":
    main()
