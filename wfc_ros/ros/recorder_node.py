"""Recorder node: the graph's topics, live, into a rosbag2 MCAP bag (wfc_ros.ros.bag).

Records every topic by default, or those listed in ``topics`` and/or matching ``topic_regex``,
as serialized CDR (no decode/re-encode). Topics are discovered every ``discovery_period_s``;
a topic whose type has no .msg definition installed is skipped with a warning. Subscriptions
match the publishers' QoS (transient local when they are, so latched models are recorded).
The bag is finalised on SIGINT and SIGTERM, after taking what is already in flight (drain);
after SIGKILL at most ``flush_period_s`` of data is lost from the file, and a restarted recorder
(``append``) gets it again from the publishers, which offer transient local (node_util.offered). Messages it misses (a gap in a
single publisher's sequence numbers, or a DDS message-lost event) are counted, logged and
written to metadata.yaml (custom_data messages_lost). /diagnostics at 1 Hz: OK while recording, WARN when messages were lost
or a topic was skipped. Run:
  ros2 run wfc_ros recorder_node --ros-args -p bag_path:=runs/today
"""
from __future__ import annotations

import re
import sys
import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wfc_ros.ros.bag import BagWriter, message_class, msg_text, qos_profile
from wfc_ros.core import diagnostics as dg
from wfc_ros.ros.node_util import Diagnostics, declare_params, run_node
from wfc_ros.core.params import Param, ParamError, spec

NODE_NAME = "recorder"
DRAIN_QUIET_S = 0.3  # asked to stop: keep recording until this long without a message ...
DRAIN_MAX_S = 3.0  # ... or this long in all

RECORDER_PARAMS = spec((
    Param("bag_path", "", "", "bag directory to create (must not exist or be empty); '' = bag_<UTC time>", ""),
    Param("topics", [""], "", "topics to record; [''] = all (see topic_regex)", "ros2 bag record"),
    Param("topic_regex", "", "", "also record topics matching this regular expression; '' = none (or all if topics is empty)", "ros2 bag record -e"),
    Param("exclude", ["/parameter_events", "/rosout"], "", "topics never recorded", "ros2 bag record defaults"),
    Param("flush_period_s", 1.0, "s", "a chunk and metadata.yaml are written at least this often (SIGKILL loses at most this)", "issue 5", lo=0.05, hi=60.0),
    Param("discovery_period_s", 0.2, "s", "how often new topics are looked for", "our choice", lo=0.01),
    Param("append", False, "", "if bag_path already holds a bag, add a split (a new .mcap file listed in its metadata.yaml) instead of refusing: what a restarted recorder does", "rosbag2 splits; `wfc up` supervision"),
))


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, RECORDER_PARAMS, lambda new: "restart the recorder to change it")
        path = v["bag_path"] or time.strftime("bag_%Y%m%d_%H%M%S", time.gmtime())
        self.closed = False
        try:
            self.writer = BagWriter(path, v["flush_period_s"], append=v["append"])
        except (FileExistsError, OSError) as exc:
            raise ParamError(f"node '{self.get_name()}': bag_path: {exc}") from None
        # a restarted recorder (append) is sent again what the publishers still hold (they offer
        # transient local): what the earlier splits already have is written once
        self.already = self.recorded_before() if v["append"] else set()
        self.duplicates = 0
        self.listed = {t for t in v["topics"] if t}
        self.regex = re.compile(v["topic_regex"]) if v["topic_regex"] else None
        self.subs = {}
        self.skipped = set()
        self.lost = 0
        self.last_seq = {}
        self.latest_only = set()   # latched topics (transient local, keep last 1)
        self.create_timer(v["discovery_period_s"], self.discover)
        self.create_timer(min(0.2, v["flush_period_s"] / 2), self.writer.maybe_flush)
        self.increase = dg.Increase()
        self.diag = Diagnostics(self, self.diagnostics, hardware_id="recorder")
        self.get_logger().info(f"recording into {self.writer.path}")

    def diagnostics(self) -> list:
        values = {"path": str(self.writer.path), "messages": self.writer.count, "topics": len(self.subs),
                  "messages_lost": self.lost, "topics_skipped": ", ".join(sorted(self.skipped)) or "-"}
        new = self.increase.take(lost=self.lost)["lost"]
        if new:
            return [("bag", dg.Status(dg.WARN, f"{new} message(s) lost in the last period", values))]
        if self.skipped:
            return [("bag", dg.Status(dg.WARN, f"recording; {len(self.skipped)} topic(s) skipped (no type)", values))]
        return [("bag", dg.Status(dg.OK, f"recording {len(self.subs)} topics", values))]

    def wanted(self, topic: str) -> bool:
        if topic in self.values["exclude"]:
            return False
        if not self.listed and not self.regex:
            return True
        return topic in self.listed or bool(self.regex and self.regex.search(topic))

    def discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped or not self.wanted(topic):
                continue
            type_name = types[0]
            try:
                msg_text(type_name)
                cls = message_class(type_name)
            except (LookupError, ImportError, AttributeError, ValueError) as exc:
                self.skipped.add(topic)
                self.get_logger().warning(f"{topic}: type {type_name} skipped ({exc})")
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            latched = any(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            if all(p.qos_profile.depth == 1 and p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                   for p in pubs):
                self.latest_only.add(topic)
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            offered = [qos_profile(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                                   p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                                   max(1, p.qos_profile.depth)) for p in pubs]
            self.writer.add_topic(topic, type_name, offered)
            events = SubscriptionEventCallbacks(message_lost=lambda st, t=topic: self.on_lost(t, st))
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, info, t=topic: self.on_message(t, data, info), qos, raw=True,
                event_callbacks=events)
            self.get_logger().info(f"recording {topic} [{type_name}]")

    def on_lost(self, topic: str, status):
        """DDS reports samples lost before they reached us: count and say so. A latched topic
        (transient local, keep last 1: the models) keeps only its newest sample, so one
        superseded on its way is not a loss (a model re-sent to a new reader, say)."""
        if topic in self.latest_only:
            return
        n = int(getattr(status, "total_count_change", 0) or 0)
        self.lost += n
        self.get_logger().warning(f"{topic}: {n} message(s) lost before recording ({self.lost} in all)")

    def recorded_before(self) -> set:
        """(topic, CDR bytes) hashes of every message in the bag's earlier splits."""
        from wfc_ros.ros.bag import read_bag
        try:
            return {hash((m.topic, m.data)) for m in read_bag(self.writer.path).messages}
        except (OSError, ValueError) as exc:
            self.get_logger().warning(f"{self.writer.path}: earlier splits not read ({exc}); "
                                      "messages sent again are recorded twice")
            return set()

    def on_message(self, topic: str, data: bytes, info: dict):
        self.check_sequence(topic, info)
        if self.already:
            key = hash((topic, bytes(data)))
            if key in self.already:
                self.already.discard(key)
                self.duplicates += 1
                return
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def check_sequence(self, topic: str, info: dict):
        # a gap in the publisher's sequence numbers is a message we never got (one publisher)
        # (sequence numbers are per publisher and the message info does not say which one:
        # checked only while the topic has a single publisher, e.g. not /diagnostics)
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        if seq is None or topic in self.latest_only or self.count_publishers(topic) != 1:
            self.last_seq.pop(topic, None)
        else:
            last = self.last_seq.get(topic)
            if last is not None and seq <= last:
                last = None   # a new publisher (a restarted node): its numbers start again
            if last is not None and seq > last + 1:
                self.lost += seq - last - 1
                self.get_logger().warning(f"{topic}: {seq - last - 1} message(s) missed "
                                          f"({self.lost} in all): the recorder fell behind",
                                          throttle_duration_sec=1.0)
            self.last_seq[topic] = seq

    def drain(self, executor, quiet_s: float = DRAIN_QUIET_S, max_s: float = DRAIN_MAX_S):
        """Asked to stop: take what DDS already holds for us until quiet_s pass without a
        message (at most max_s), so that the samples sent just before the stop are in the bag."""
        # no status of its own from here on: one sent now could still be in flight when the
        # drain ends, and be counted as published but not recorded
        self.diag.timer.cancel()
        end = time.monotonic() + max_s
        last, seen = time.monotonic(), self.writer.count
        while time.monotonic() < end and time.monotonic() - last < quiet_s:
            executor.spin_once(timeout_sec=0.02)
            if self.writer.count != seen:
                last, seen = time.monotonic(), self.writer.count

    def close_outputs(self):
        """Finalise the bag (once): before the DDS teardown, which run_node bounds in time."""
        if self.closed:
            return
        self.closed = True
        self.writer.custom["messages_lost"] = str(self.lost)
        if self.duplicates:
            self.writer.custom["messages_already_recorded"] = str(self.duplicates)
        self.writer.close()
        self.get_logger().info(f"bag closed: {self.writer.count} messages in {self.writer.path}"
                               f"{f', {self.lost} lost before recording' if self.lost else ''}")

    def destroy_node(self):
        self.close_outputs()
        return super().destroy_node()


def main(argv=None):
    sys.exit(run_node(lambda a: RecorderNode(), NODE_NAME, RECORDER_PARAMS, argv))


if __name__ == "__main__":
    main()
