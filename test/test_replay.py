"""Replay (issue 5): a recorded closed-loop run's plant topics, replayed into fresh
identification and MPC nodes, give the same models and, open loop, the same P_ref."""
import subprocess
import sys
import time

import numpy as np
import pytest

from wfc_ros.ros.bag import deserialize, read_bag


@pytest.mark.graph
def test_replayed_plant_gives_the_same_models_and_p_ref(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from msg_schemas.msg import KoopmanModel, PowerCommand
    from wfc_ros.tools.graph import NODE_MODULES, Children, node_command
    from wfc_ros.ros.node_util import QOS_DATA, QOS_MODEL

    run = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--policy", "mpc", "--duration", "3",
                        "--out", str(run)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    rec = read_bag(run / "bag")
    rec_p = {}
    rec_models = {}
    for m in rec.messages:
        if m.topic.endswith("/p_ref"):
            c = deserialize(m)
            rec_p[(c.group_id, c.header.stamp.sec, c.header.stamp.nanosec)] = np.array(c.p_ref_pu)
        elif m.topic.endswith("/model"):
            k = deserialize(m)
            rec_models[k.group_id] = np.array(k.a_matrix)

    ctx = Context()
    rclpy.init(context=ctx)
    got_p, got_models = {}, {}
    try:
        node = Node("replay_probe", context=ctx)
        # P_ref read like the recorder reads it (keep last 1000): the replay runs at the recorded
        # pace, P_ref sets ~10 ms apart, and a keep-last-1 reader in this (busy) process once
        # kept only every fifth of the first ten
        for g in (1, 2, 3):
            node.create_subscription(PowerCommand, f"/farm/group_{g}/p_ref",
                                     lambda c: got_p.__setitem__((c.group_id, c.header.stamp.sec, c.header.stamp.nanosec),
                                                                 np.array(c.p_ref_pu)), QOS_DATA)
            node.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                     lambda k: got_models.__setitem__(k.group_id, np.array(k.a_matrix)), QOS_MODEL)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        pf = run / "controller_params.yaml"  # the same identification and MPC parameters as the run
        with Children(tmp_path / "logs") as ch:
            ch.start("identification", node_command(NODE_MODULES["identification"], str(pf), "identification"))
            ch.start("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))
            end = time.monotonic() + 30
            while len(got_models) < 3 and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            # the MPC joins the tick once it has every model; start when both nodes listen
            end = time.monotonic() + 30
            while time.monotonic() < end and not (
                    node.count_subscribers("/grid/state") >= 1
                    and all(node.count_subscribers(f"/farm/group_{g}/state") >= 2 for g in (1, 2, 3))):
                ex.spin_once(timeout_sec=0.05)
            time.sleep(0.5)
            plant = ["/grid/state"] + [f"/farm/group_{g}/state" for g in (1, 2, 3)]
            rp = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", "replay", str(run / "bag"),
                                   "--topics", *plant], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            end = time.monotonic() + 60
            while rp.poll() is None and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.02)
            for _ in range(50):
                ex.spin_once(timeout_sec=0.02)
            assert rp.returncode == 0, rp.stderr.read()[-2000:]
    finally:
        rclpy.shutdown(context=ctx)
    for g in (1, 2, 3):
        np.testing.assert_array_equal(got_models[g], rec_models[g])
    common = sorted(set(rec_p) & set(got_p))
    assert len(common) >= 0.9 * len(rec_p) and len(rec_p) >= 90  # 31 steps x 3 groups
    for key in common:
        np.testing.assert_allclose(got_p[key], rec_p[key], atol=1e-6)


@pytest.mark.graph
def test_replay_rate_start_topics_and_clock(tmp_path):
    """A reference bag replayed at 4x from 5 s into the bag, two topics only: the right
    messages, spaced by a quarter of their recorded spacing, and /clock from the bag."""
    import rclpy
    from pathlib import Path
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from msg_schemas.msg import GridState, TurbineGroupState
    from rosgraph_msgs.msg import Clock
    from wfc_ros.ros.node_util import QOS_DATA

    bag = Path(__file__).resolve().parent.parent / "bags" / "droop_kdf0.2"
    # the bag was recorded as fast as the graph ran: its log times (receive times) span well
    # under a second, so the offset is a fraction of that span
    sel = [m for m in read_bag(bag).messages if m.topic in ("/grid/state", "/farm/group_1/state")]
    t0 = min(m.log_time_ns for m in sel)
    start_s = 0.3 * (max(m.log_time_ns for m in sel) - t0) * 1e-9
    rec = [m for m in sel if m.topic == "/grid/state" and m.log_time_ns >= t0 + start_s * 1e9]
    expect = [deserialize(m).step for m in rec]
    ctx = Context()
    rclpy.init(context=ctx)
    grid, other, clock = [], [], []
    try:
        node = Node("replay_probe2", context=ctx)
        node.create_subscription(GridState, "/grid/state", lambda m: grid.append((time.monotonic(), m.step)), QOS_DATA)
        node.create_subscription(TurbineGroupState, "/farm/group_2/state", other.append, QOS_DATA)
        # a subscriber on every replayed topic, so the replay starts once they have all matched
        node.create_subscription(TurbineGroupState, "/farm/group_1/state", lambda m: None, QOS_DATA)
        node.create_subscription(Clock, "/clock", clock.append, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        rp = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", "replay", str(bag), "--rate", "4",
                               "--start", f"{start_s:.6f}", "--topics", "/grid/state", "/farm/group_1/state",
                               "--wait-for-subscribers", "60"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + 60
        while rp.poll() is None and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        for _ in range(30):
            ex.spin_once(timeout_sec=0.02)
        assert rp.returncode == 0, rp.stderr.read()[-2000:]
    finally:
        rclpy.shutdown(context=ctx)
    assert [s for _, s in grid] == expect and len(expect) > 20
    assert other == []  # not in the topic list
    assert clock  # the bag's own /clock is not in the list, so replay publishes one
    span_rec = (rec[-1].log_time_ns - rec[0].log_time_ns) * 1e-9
    span = grid[-1][0] - grid[0][0]
    assert span == pytest.approx(span_rec / 4, rel=0.5, abs=0.02)
