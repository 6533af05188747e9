"""`wfc replay BAG`: republish a recorded bag on its original topics with its original timing.

Messages go out as recorded (serialized CDR, no decode), spaced by their log times divided
by ``rate``, from ``start_s`` into the bag, for a topic list (default all), optionally
looping. Publishers use the recorded offered QoS (transient local stays transient local).
If the bag has no /clock, one is published from the log times (rosgraph_msgs/Clock), so
nodes with use_sim_time run against the replay.
"""
from __future__ import annotations

import time
from pathlib import Path

from wfc_ros.ros.bag import BagContents, message_class, read_bag


# after every subscriber matched on our side: time for the subscribers to match on theirs (a
# test's MPC missed the first 19 steps of a 3 s bag, about 1.8 s, with 0.3 s here)
SETTLE_S = 1.0


def _qos(bag: BagContents, topic: str):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    latched, reliable, depth = False, True, 1
    info = (bag.metadata or {}).get("rosbag2_bagfile_information", {})
    for t in info.get("topics_with_message_count", []):
        md = t.get("topic_metadata", {})
        if md.get("name") == topic:
            profiles = md.get("offered_qos_profiles") or []
            if isinstance(profiles, list) and profiles:
                latched = any(p.get("durability") == "transient_local" for p in profiles)
                reliable = all(p.get("reliability") == "reliable" for p in profiles)
                depth = max(int(p.get("depth") or 1) for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth if latched else 1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def replay(bag_path: str | Path, rate: float = 1.0, start_s: float = 0.0, topics=None, loop: bool = False,
           clock: bool = True, wait_subscribers_s: float = 2.0, progress=None, log=print) -> int:
    """Publish the bag; returns the number of messages published."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    if rate <= 0:
        raise ValueError("rate must be > 0")
    bag = read_bag(bag_path)
    for p in bag.problems:
        log(f"wfc replay: warning: {p}")
    msgs = [m for m in bag.messages if topics is None or m.topic in topics]
    if not msgs:
        raise ValueError(f"{bag_path}: nothing to replay" + (f" on {sorted(topics)}" if topics else ""))
    msgs.sort(key=lambda m: m.log_time_ns)
    t_bag0 = msgs[0].log_time_ns + int(start_s * 1e9)
    span_s = (msgs[-1].log_time_ns - msgs[0].log_time_ns) * 1e-9
    msgs = [m for m in msgs if m.log_time_ns >= t_bag0]
    if not msgs:
        raise ValueError(f"{bag_path}: --start {start_s} s is past the end of the bag ({span_s:.3f} s long)")
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("wfc_replay", context=ctx)
    pubs = {}
    for m in msgs:
        if m.topic in pubs:
            continue
        try:
            pubs[m.topic] = node.create_publisher(message_class(m.type), m.topic, _qos(bag, m.topic))
        except (ImportError, AttributeError, ValueError) as exc:
            pubs[m.topic] = None
            log(f"wfc replay: warning: {m.topic}: type {m.type} not available ({exc}); skipped")
    clock_pub = None
    if clock and "/clock" not in pubs:
        from rosgraph_msgs.msg import Clock
        clock_pub = node.create_publisher(Clock, "/clock", 10)
    # give subscribers that are already running a moment to match
    # (every subscriber the graph knows of matched to our publisher, after a first moment of
    # discovery; a topic with several subscribers is not started when only one has matched)
    t0 = time.monotonic()
    t_end = t0 + wait_subscribers_s
    while time.monotonic() < t_end and not (time.monotonic() - t0 > 0.5 and all(
            p.get_subscription_count() >= max(1, node.count_subscribers(t)) for t, p in pubs.items() if p)):
        time.sleep(0.05)
    # matching is not symmetric: a subscriber counted here may not yet receive (as the grid's
    # startup_settle_s); a short bag would otherwise be over before it does
    time.sleep(SETTLE_S)
    n = 0
    try:
        while True:
            t_wall0 = time.monotonic()
            last_clock = -1.0
            for m in msgs:
                due = t_wall0 + (m.log_time_ns - t_bag0) * 1e-9 / rate
                while (dt := due - time.monotonic()) > 0:
                    time.sleep(min(dt, 0.01))
                if clock_pub is not None and time.monotonic() - last_clock > 0.01:
                    from rosgraph_msgs.msg import Clock
                    c = Clock()
                    c.clock.sec, c.clock.nanosec = divmod(m.log_time_ns, 1_000_000_000)
                    clock_pub.publish(c)
                    last_clock = time.monotonic()
                pub = pubs[m.topic]
                if pub is not None:
                    pub.publish(m.data)  # serialized CDR, as recorded
                    n += 1
                if progress and n % 500 == 0:
                    progress(n, len(msgs))
            if not loop:
                break
        time.sleep(0.2)  # let the last messages leave
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return n
