"""View node: the graph's topics, live, to the Foxglove app through the Foxglove SDK's WebSocket
server (ws://127.0.0.1:8765 by default).

Served: /grid/state, /farm/group_<id>/state and /p_ref of every group, /mpc/status and
/diagnostics, each as the CDR bytes DDS delivers (subscribed raw, never decoded) with its ROS 2
message definition (schema encoding ros2msg): what the bags record, so one layout opens both.
Derived, as JSON with a JSON Schema (wfc_ros.core.view): /view/farm_response (the farm's
delivered power against the droop requirement -K_df delta_f W) and /view/group_<id>/rotor_speed
(the group's rotor speeds against omega_min and omega_max). The node subscribes to a topic only
while a client watches its channel or a derived channel made from it (checked every 0.1 s), so
with no client the graph has no reader more; the derived channels decode only then. The server has no authentication: binding another address than localhost is logged as a
warning. Run:
  ros2 run wfc_ros view_node --ros-args -p group_ids:=[1,2,3] -p port:=8765
"""
from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wfc_ros.core import diagnostics as dg
from wfc_ros.core import view
from wfc_ros.core.params import Param, ParamError, spec
from wfc_ros.ros.bag import decode_cdr, message_class, ros2msg_schema
from wfc_ros.ros.node_util import QOS_DIAGNOSTICS, Diagnostics, declare_params, run_node, set_niceness

NODE_NAME = "view"
SUBSCRIBE_PERIOD_S = 0.1   # how often the DDS subscriptions follow what the clients watch
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")

VIEW_PARAMS = spec((
    Param("host", "127.0.0.1", "", "address the WebSocket server binds (it has no authentication: keep it local)",
          "Foxglove SDK default"),
    Param("port", 8765, "", "WebSocket port (0: any free port, logged)", "Foxglove SDK default", lo=0, hi=65535),
    Param("group_ids", [1, 2, 3], "", "turbine groups whose topics are served", "paper case study"),
    Param("kdf_pu_per_hz", 0.2, "pu/Hz", "K_df of the requirement on /view/farm_response", "paper IV.A", lo=0.0),
    Param("niceness", 10, "", "nice value of the view's process: it yields the CPU to the control loop's nodes "
          "(0: as they run)", "a display, off the control path", lo=0, hi=19),
))
# What the view reads: best effort, a short queue. A display may drop a sample; a reliable
# reader would have every publisher of the loop keep and resend for it.
QOS_VIEW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def served_topics(group_ids) -> list[tuple[str, str, object]]:
    """(topic, type, QoS) of every topic the view serves."""
    out = [("/grid/state", "msg_schemas/msg/GridState", QOS_VIEW)]
    for g in group_ids:
        out += [(f"/farm/group_{g}/state", "msg_schemas/msg/TurbineGroupState", QOS_VIEW),
                (f"/farm/group_{g}/p_ref", "msg_schemas/msg/PowerCommand", QOS_VIEW)]   # no deadline: a replay has none
    out += [("/mpc/status", "msg_schemas/msg/MpcStatus", QOS_VIEW),
            ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QOS_DIAGNOSTICS)]
    return out


class ViewNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        import foxglove
        self.values = v = declare_params(self, VIEW_PARAMS, lambda new: "restart the view to change it")
        if v["host"] not in LOCAL_HOSTS:
            self.get_logger().warning(f"the view binds {v['host']}: its WebSocket server has no authentication; "
                                      "anyone who reaches the port sees the graph's topics")
        try:
            self.server = foxglove.start_server(name="wfc_ros", host=v["host"], port=v["port"])
        except Exception as exc:   # noqa: BLE001 - the SDK raises its own error type
            raise ParamError(f"node '{self.get_name()}': cannot serve on {v['host']}:{v['port']}: {exc}") from None
        self.port = self.server.port
        self.channels, self.subs, self.sent = {}, {}, 0
        self.undecoded, self.undecoded_reason, self.increase = 0, "", dg.Increase()
        self.topics = {t: (type_name, qos) for t, type_name, qos in served_topics(v["group_ids"])}
        for topic, (type_name, _) in self.topics.items():
            schema = foxglove.Schema(name=type_name.replace("/msg/", "/"), encoding="ros2msg",
                                     data=ros2msg_schema(type_name).encode())
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        self.response = foxglove.Channel(view.RESPONSE_TOPIC, schema=view.FARM_RESPONSE_SCHEMA)
        self.speeds = {g: foxglove.Channel(view.rotor_speed_topic(g), schema=view.ROTOR_SPEED_SCHEMA)
                       for g in v["group_ids"]}
        self.derived = {view.RESPONSE_TOPIC: self.response,
                        **{view.rotor_speed_topic(g): ch for g, ch in self.speeds.items()}}
        # DDS subscriptions only for what a client watches: with none, the graph has no reader more
        self.create_timer(SUBSCRIBE_PERIOD_S, self.follow_clients)
        self.farm = view.FarmView(v["kdf_pu_per_hz"])
        self.diag = Diagnostics(self, self.diagnostics, hardware_id="view")
        self.get_logger().info(f"serving {len(self.channels)} topics on ws://{v['host']}:{self.port} "
                               "(open it in Foxglove: Open connection, Foxglove WebSocket)")

    def needed(self) -> set:
        """The topics some client's channel needs now: its own, or a derived channel's sources."""
        out = {t for t, ch in self.channels.items() if ch.has_sinks()}
        if self.response.has_sinks():
            out |= {t for t in self.topics if t.endswith("/state")}   # the grid's and every group's
        out |= {f"/farm/group_{g}/state" for g, ch in self.speeds.items() if ch.has_sinks()}
        return out

    def follow_clients(self) -> None:
        """Subscribe to the topics clients watch, and drop the others."""
        need = self.needed()
        for topic in need - set(self.subs):
            type_name, qos = self.topics[topic]
            self.subs[topic] = self.create_subscription(
                message_class(type_name), topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)
        for topic in set(self.subs) - need:
            self.destroy_subscription(self.subs.pop(topic))

    def on_message(self, topic: str, data: bytes) -> None:
        ch = self.channels[topic]
        if ch.has_sinks():
            ch.log(bytes(data))
            self.sent += 1
        try:
            self.derive(topic, data)
        except Exception as exc:   # noqa: BLE001 - bytes of another definition (an old bag): counted, skipped
            self.undecoded += 1
            self.undecoded_reason = f"{topic}: {exc}"

    def derive(self, topic: str, data: bytes) -> None:
        """The derived channels, from the topics they need, while a client subscribes to them."""
        if self.farm.uses(topic, self.watched):
            for channel, payload, t_ns in self.farm.derive(topic, decode_cdr(data, self.topics[topic][0]), self.watched):
                self.derived[channel].log(payload, log_time=t_ns)

    def watched(self, channel: str) -> bool:
        return self.derived[channel].has_sinks()

    def diagnostics(self) -> list:
        values = {"port": self.port, "host": self.values["host"], "messages_sent": self.sent,
                  "topics_subscribed": len(self.subs),
                  "messages_not_decoded": self.undecoded}
        new = self.increase.take(undecoded=self.undecoded)["undecoded"]
        if new:
            return [("server", dg.Status(dg.WARN, f"{new} message(s) not decoded for the derived channels: "
                                                  f"{self.undecoded_reason}", values))]
        return [("server", dg.Status(dg.OK, f"serving on port {self.port}", values))]

    def destroy_node(self):
        self.server.stop()
        return super().destroy_node()


def main(argv=None):
    def make(_argv):
        node = ViewNode()
        # the node's executable only: a view built inside another process leaves that one alone
        node.get_logger().info(f"niceness {set_niceness(node.values['niceness'])}")
        return node
    sys.exit(run_node(make, NODE_NAME, VIEW_PARAMS, argv))


if __name__ == "__main__":
    main()
