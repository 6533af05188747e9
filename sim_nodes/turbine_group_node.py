"""Turbine group node: one DFIG group (aggregated, or one unit per turbine).

Subscribes /grid/state (the lock-step tick) and /farm/group_<id>/p_ref; publishes
/farm/group_<id>/state, and /diagnostics at 1 Hz (commands: following the central P_ref,
or fallen back to the local mode; grid tick: STALE when it stops). Run one per group, e.g.
  ros2 run wfc_ros turbine_group_node --ros-args --params-file paper_case.yaml -r __node:=turbine_group_2
"""
from __future__ import annotations

import sys
import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from msg_schemas.msg import GridState, PowerCommand, TurbineGroupState
from sim_nodes.farm import GroupSim
from sim_nodes.scenario import GROUP_NODE_PARAMS, GroupPlant
from wfc_ros.core import diagnostics as dg
from wfc_ros.ros.convert import from_time_msg, state_msg
from sim_nodes.ticks import IGNORE, JOIN, NEXT, TickGate, WriterCount
from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DATA, Diagnostics, declare_params, offered, counted, run_node

RUNTIME_PARAMS = {"control_mode", "kdf_pu_per_hz", "command_timeout_s"}
TICK_TIMEOUT_S = 2.0  # wall time without a grid tick before the tick input is reported STALE

NODE_NAME = "turbine_group"


class TurbineGroupNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, GROUP_NODE_PARAMS, self.on_param_change, RUNTIME_PARAMS)
        self.plant = GroupPlant.build(v)
        self.sim = GroupSim(self.plant, v["dt_s"])
        self.gid = v["group_id"]
        self.dt_ns = int(round(v["dt_s"] * 1e9))
        self.k = None          # step of the current state; None until initialised
        self.tick = None       # GridState of the step waiting to be taken
        self.gate = TickGate()  # which /grid/state samples are taken (sim_nodes.ticks)
        self.tick_wall = 0.0
        self.last_sample = None
        self.pub = counted(self.create_publisher(TurbineGroupState, f"/farm/group_{self.gid}/state", offered(QOS_DATA)))
        self.create_subscription(GridState, "/grid/state", self.on_tick, QOS_DATA)
        self.deadline_misses = dg.PeriodCounter()
        self.create_subscription(PowerCommand, f"/farm/group_{self.gid}/p_ref", self.on_command, QOS_COMMAND,
                                 event_callbacks=SubscriptionEventCallbacks(deadline=self.on_deadline))
        self.create_timer(0.2, self.announce)
        self.create_timer(0.01, self.check_wait)
        self.done = False
        self.increase = dg.Increase()
        self.ticks_ignored = dg.Increase()
        self.sources: set = set()          # who sent P_ref in this diagnostics period (`source`)
        self.writers = WriterCount()       # sim_nodes.ticks: the one-writer policy's count
        Diagnostics(self, self.diagnostics, hardware_id=f"turbine_group_{self.gid}")

    def on_deadline(self, status):
        """DDS: no P_ref within the command deadline (wall time)."""
        self.deadline_misses.add(int(getattr(status, "total_count_change", 1) or 1))

    def diagnostics(self) -> list:
        c = self.plant.control.counters
        new = self.increase.take(stale=c.stale, rejected=c.rejected, clamped=c.clamped, wrong_shape=c.wrong_shape,
                                 future=c.future, rate_limited=c.rate_limited, underspeed=c.underspeed)
        sources, self.sources = self.sources, set()
        writers = self.writers.update(self.count_publishers(f"/farm/group_{self.gid}/p_ref"), sources)
        local = self.plant.control.local_mode
        mode = int(self.last_sample["mode"].max()) if self.last_sample is not None else None
        values = {"mode": {0: "mppt", 1: "droop", 2: "central"}.get(mode, "-"),
                  "local_mode": local, "step": self.k if self.k is not None else "-",
                  "commands_rejected": c.rejected, "commands_clamped": c.clamped,
                  "commands_stale": c.stale, "commands_wrong_shape": c.wrong_shape,
                  "commands_future": c.future, "commands_rate_limited": c.rate_limited,
                  "commands_underspeed": c.underspeed, "p_ref_writers": writers,
                  "p_ref_sources": ", ".join(sorted(sources)) or "-",
                  "deadline_missed_in_period": self.deadline_misses.take()}
        if writers > 1:  # policy: one writer per P_ref topic (the MPC); see msg_schemas/README.md
            cmd = dg.Status(dg.WARN, f"{writers} writers on /farm/group_{self.gid}/p_ref: only one (the MPC) "
                                     "may command; the envelope still holds", values)
        elif new["rejected"] or new["wrong_shape"] or new["future"]:
            cmd = dg.Status(dg.WARN, f"{new['rejected'] + new['wrong_shape'] + new['future']} P_ref value(s) or "
                                     "command(s) rejected in the last period: those units use the local mode", values)
        elif new["stale"]:
            cmd = dg.Status(dg.WARN, f"no fresh central P_ref: local {local} in {new['stale']} step(s) "
                                     "of the last period", values)
        elif new["clamped"] or new["rate_limited"] or new["underspeed"]:
            cmd = dg.Status(dg.WARN, f"P_ref held inside the envelope in the last period: {new['clamped']} clamped "
                                     f"to the unit limits, {new['rate_limited']} rate-limited, {new['underspeed']} "
                                     "held to MPPT below omega_min", values)
        elif self.plant.control.ever_commanded:
            cmd = dg.Status(dg.OK, "following the central P_ref", values)
        else:
            cmd = dg.Status(dg.OK, f"local {local} (no central command)", values)
        age = None if not self.tick_wall else time.monotonic() - self.tick_wall
        ignored = sum(self.gate.ignored.values())
        tick = dg.input_status("grid tick", age, TICK_TIMEOUT_S, self.ticks_ignored.take(n=ignored)["n"],
                               self.gate.last_reason, ticks_ignored=ignored)
        return [("commands", cmd), ("grid tick", tick)]

    # -- parameters that may change at run time ------------------------------------------
    def on_param_change(self, new: dict):
        c = self.plant.control
        if "control_mode" in new:
            try:
                c.check_mode(new["control_mode"])
            except ValueError as exc:
                return f"control_mode: {exc}"
            c.local_mode = new["control_mode"]
        if "kdf_pu_per_hz" in new:
            c.kdf_pu_per_hz = new["kdf_pu_per_hz"]
        if "command_timeout_s" in new:
            c.command_timeout_s = new["command_timeout_s"]
        return None

    def initialise(self, k: int):
        (self.last_sample,) = self.sim.initialise(k)
        self.k = k

    def announce(self):
        """Before the first tick: publish the initial state once enough subscribers see it."""
        if self.tick is None and (self.k is None or self.k == 0):
            if self.k is None:
                self.initialise(0)
            if self.pub.get_subscription_count() >= self.values["min_subscribers"]:
                self.publish(0)

    def on_tick(self, msg: GridState):
        k = int(msg.step)
        action, why = self.gate.decide(k, self.k, self.tick is not None, msg.frequency_hz, msg.f_ref_hz,
                                       msg.delta_f_hz)
        if action == IGNORE:
            self.get_logger().warning(f"/grid/state step {k} ignored: {why}", throttle_duration_sec=1.0)
            return
        if action == JOIN:
            self.initialise(k)  # (re)started mid-run: join at the current step
            self.get_logger().info(f"joined at step {k}")
        if action == NEXT and self.tick is not None:
            # the next tick came before this step's command: take the step now (local mode
            # unless the command is in), so that no state is skipped
            self.try_step(force=True)
        if k > self.k:
            self.get_logger().warning(f"missed ticks {self.k}..{k - 1}; re-synchronising")
            self.k = k
        self.tick = msg
        self.tick_wall = time.monotonic()
        self.try_step()

    def on_command(self, msg: PowerCommand):
        self.sources.add(msg.source.split(":")[0] or "?")
        if msg.group_id != self.gid:
            self.plant.control.counters.wrong_shape += 1
            self.get_logger().warning(f"P_ref for group {msg.group_id} on group {self.gid}'s topic: ignored")
            return
        now_s = self.k * self.values["dt_s"] if self.k is not None else None
        reason = self.plant.control.accept_command(from_time_msg(msg.header.stamp) * 1e-9, list(msg.p_ref_pu), now_s)
        if reason:
            self.get_logger().warning(f"P_ref from '{msg.source}': {reason}")
        self.try_step()

    def check_wait(self):
        if self.tick is not None and time.monotonic() - self.tick_wall > self.values["command_wait_s"]:
            self.try_step(force=True)

    def try_step(self, force: bool = False):
        if self.tick is None:
            return
        t = self.k * self.values["dt_s"]
        if self.values["wait_for_command"] and not force and not self.plant.control.has_command_for(t):
            return
        (self.last_sample,) = self.sim.step(self.k, self.tick.delta_f_hz)
        self.k += 1
        self.tick = None
        self.publish(self.k)

    def publish(self, k: int):
        self.pub.publish(state_msg(self.plant, self.last_sample, k * self.dt_ns))


def main(argv=None):
    sys.exit(run_node(lambda a: TurbineGroupNode(), NODE_NAME, GROUP_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
