"""Central MPC node: every step, one P_ref per group from the farm controller (wfc_ros.core.controller).

A managed (lifecycle) node. Unconfigured it only declares its parameters; `configure`
creates its topics, `activate` starts commanding, `deactivate` stops it (the turbines fall
back to their local mode after their P_ref timeout), `cleanup` drops the topics again.
`autostart: true` configures and activates it at start-up.

Subscribes /grid/state (frequency; the step tick), /farm/group_<id>/state and
/farm/group_<id>/model (transient local); publishes /farm/group_<id>/p_ref (stamped t_k) and
/mpc/status. Frequency samples the controller refuses (repeated, out of order, non-finite,
inconsistent, out of range) are counted. Run:
  ros2 run wfc_ros mpc_node --ros-args --params-file mpc.yaml
  wfc lifecycle mpc configure && wfc lifecycle mpc activate      (or autostart: true)
Operators set `policy`, `kdf_pu_per_hz`, `stale_after_s` and `time_budget_s` at run time.
/diagnostics (1 Hz): the controller, the frequency input, and each group's model and state.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from msg_schemas.msg import GridState, KoopmanModel, MpcStatus, PowerCommand, TurbineGroupState
from wfc_ros.core import diagnostics as dg
from wfc_ros.core.controller import CONTROLLER_PARAMS, RUNTIME_SETTINGS, FarmController
from wfc_ros.core.params import Param, spec
from wfc_ros.ros.convert import (command_msg, command_source, from_time_msg, group_state, model_from_msg,
                                 status_msg, step_of)
from wfc_ros.ros.node_util import (QOS_COMMAND, QOS_DATA, QOS_MODEL, Diagnostics, declare_params,
                                   guard_lifecycle_service, run_node, set_thread_priority)

NODE_NAME = "mpc"
RUNTIME_PARAMS = {*RUNTIME_SETTINGS, "frequency_timeout_s", "model_max_age_s"}

MPC_NODE_PARAMS = spec(CONTROLLER_PARAMS.values(), (
    Param("autostart", False, "", "configure and activate at start-up (false: wait for a lifecycle manager)", "ROS 2 managed nodes"),
    Param("model_wait_s", 10.0, "s", "wall time to wait for every model before joining the grid's tick", "our choice", lo=0.0),
    Param("frequency_timeout_s", 1.0, "s", "wall time without a frequency sample before the input is reported STALE", "our choice (10 steps)", lo=0.0, lo_open=True),
    Param("model_max_age_s", 300.0, "s", "a model older than this (sim time since its newest sample) is reported WARN", "our choice (half the 10 min window)", lo=0.0, lo_open=True),
    Param("thread_priority", 50, "", "SCHED_FIFO priority of the node process (executor: callbacks and the QP step; middleware threads); 0 = normal scheduling; refused without CAP_SYS_NICE or an rtprio limit: a warning, normal scheduling", "ros2_control controller_manager (same name and default)", lo=0, hi=99),
))


class MpcNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, MPC_NODE_PARAMS, self.on_param_change)
        self.gids = list(v["group_ids"])
        self.pubs, self.status_pub, self.subs, self.tick_sub, self.join_timer = {}, None, [], None, None
        self.ctrl = FarmController(v, self.get_logger().info)
        self.lifecycle = "unconfigured"   # set by the transition callbacks below
        self.rejected_ticks = dg.PeriodCounter()
        self.rejected_models = {g: dg.PeriodCounter() for g in self.gids}
        self.period = dg.StepPeriod()
        self.model_stamp_ns: dict = {}
        self.last_tick_wall, self.frequency_silent = None, False
        self.scheduling = "unchanged (thread_priority is applied by the node's executable)"
        guard_lifecycle_service(self)
        self.diag = Diagnostics(self, self.diagnostics, hardware_id="wind_farm_controller")
        self.create_timer(0.25, self.watch_frequency)
        if v["autostart"]:
            self.trigger_configure()
            self.trigger_activate()
        else:
            self.get_logger().info("unconfigured: waiting for configure and activate "
                                   "(wfc lifecycle mpc configure|activate, or autostart: true)")

    def apply_thread_priority(self) -> None:
        """Run the process under SCHED_FIFO thread_priority (main() calls it, like
        ros2_control_node: a node built inside another process leaves its scheduling alone)."""
        prio = self.values["thread_priority"]
        applied, self.scheduling = set_thread_priority(prio)
        if prio and not applied:
            self.get_logger().warning(f"thread_priority {prio}: {self.scheduling}")
        elif applied:
            self.get_logger().info(f"scheduling: {self.scheduling}")

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self.pubs = {g: self.create_lifecycle_publisher(PowerCommand, f"/farm/group_{g}/p_ref", QOS_COMMAND)
                     for g in self.gids}
        self.status_pub = self.create_lifecycle_publisher(MpcStatus, "/mpc/status", QOS_DATA)
        for g in self.gids:
            self.subs.append(self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                                      lambda m, g=g: self.on_state(g, m), QOS_DATA))
            self.subs.append(self.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                                      lambda m, g=g: self.on_model(g, m), QOS_MODEL))
        self.t_configured = time.monotonic()
        self.join_timer = self.create_timer(0.05, self.maybe_join)
        self.get_logger().info("configured")
        return self._now("inactive")

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.get_logger().info("active: commanding P_ref")
        super().on_activate(state)
        return self._now("active")

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.get_logger().warning("inactive: no P_ref is published; the turbines fall back to their "
                                  "local mode after their command timeout")
        super().on_deactivate(state)
        return self._now("inactive")

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._drop_entities()
        self.get_logger().info("cleaned up")
        return self._now("unconfigured")

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._drop_entities()
        return self._now("finalized")

    def _now(self, label: str) -> TransitionCallbackReturn:
        self.lifecycle = label
        return TransitionCallbackReturn.SUCCESS

    def _drop_entities(self):
        for pub in list(self.pubs.values()) + ([self.status_pub] if self.status_pub else []):
            self.destroy_lifecycle_publisher(pub)
        for sub in self.subs + ([self.tick_sub] if self.tick_sub else []):
            self.destroy_subscription(sub)
        if self.join_timer is not None:
            self.destroy_timer(self.join_timer)
        self.pubs, self.status_pub, self.subs, self.tick_sub, self.join_timer = {}, None, [], None, None
        self.ctrl = FarmController(self.values, self.get_logger().info)
        self.model_stamp_ns = {}

    @property
    def state_label(self) -> str:
        return self.lifecycle

    @property
    def active(self) -> bool:
        return self.lifecycle == "active"

    # -- parameters -----------------------------------------------------------------------
    def on_param_change(self, new: dict):
        fixed = set(new) - RUNTIME_PARAMS
        if fixed:
            return f"{', '.join(sorted(fixed))}: fixed at start-up (restart the node to change)"
        self.ctrl.set_settings(**{k: x for k, x in new.items() if k in RUNTIME_SETTINGS})
        for k, val in new.items():
            self.get_logger().info(f"{k} -> {val} (from the next step)")
        return None

    # -- inputs ---------------------------------------------------------------------------
    def maybe_join(self):
        """Subscribe to the tick once every model is in (or after model_wait_s)."""
        if self.tick_sub is not None:
            return
        if self.ctrl.has_all_models() or time.monotonic() - self.t_configured > self.values["model_wait_s"]:
            missing = sorted(set(self.gids) - set(self.ctrl.models))
            if missing:
                self.get_logger().warning(f"no model yet for groups {missing}: droop allocation until they arrive")
            self.tick_sub = self.create_subscription(GridState, "/grid/state", self.on_tick, QOS_DATA)
            self.join_timer.cancel()  # not in the way of the 10 Hz steps

    def on_model(self, gid: int, msg: KoopmanModel):
        try:
            m = model_from_msg(msg)
        except ValueError as exc:
            self.rejected_models[gid].add(1, str(exc))
            self.get_logger().warning(f"rejected model: {exc}")
            return
        self.model_stamp_ns[gid] = from_time_msg(msg.header.stamp)
        self.ctrl.add_model(gid, m)
        if not self.active:
            self.ctrl.apply_models()

    def on_state(self, gid: int, msg: TurbineGroupState):
        self.ctrl.add_state(gid, step_of(msg.header.stamp, self.values["dt_s"]), group_state(msg))
        self.try_step()

    def on_tick(self, msg: GridState):
        now = time.monotonic()
        if self.frequency_silent:
            self.get_logger().info(f"frequency samples resumed after {now - self.last_tick_wall:.1f} s")
            self.frequency_silent = False
        self.last_tick_wall = now
        k = step_of(msg.header.stamp, self.values["dt_s"])
        why = self.ctrl.check_tick(k, msg.frequency_hz, msg.f_ref_hz, msg.delta_f_hz)
        if why:
            self.rejected_ticks.add(1, why)
            self.get_logger().warning(f"frequency sample rejected: {why}", throttle_duration_sec=1.0)
            return
        if self.active:
            self.ctrl.add_tick(k, msg.delta_f_hz, msg.header.stamp)
            self.try_step()

    def watch_frequency(self):
        """Say once when the frequency input goes silent (no P_ref is computed without it)."""
        t = self.last_tick_wall
        if t is not None and not self.frequency_silent and time.monotonic() - t > self.values["frequency_timeout_s"]:
            self.frequency_silent = True
            self.get_logger().warning(f"no frequency sample for {self.values['frequency_timeout_s']:g} s: "
                                      "no P_ref is published; the turbines fall back to their local mode "
                                      "after their command timeout")

    # -- outputs --------------------------------------------------------------------------
    def try_step(self):
        if not self.active:
            return
        for step in self.ctrl.take_steps():  # a new model reaches the QP after the P_ref is out
            for g in self.gids:
                self.pubs[g].publish(command_msg(g, step.p_ref_pu[g], step.stamp, command_source(step)))
            st = status_msg(step, step.stamp, time.perf_counter() - step.t0)
            self.status_pub.publish(st)
            self.period.add(step.result, st.step_time_s)
            if step.result.fallback:
                self.get_logger().warning(f"step {step.k}: fallback to droop allocation: {step.result.fallback}",
                                          throttle_duration_sec=1.0)

    def diagnostics(self) -> list:
        v, ctrl = self.values, self.ctrl
        out = [("controller", self.period.status(self.active, self.state_label, policy=v["policy"],
                                                 kdf_pu_per_hz=ctrl.v["kdf_pu_per_hz"], last_step=ctrl.last_k,
                                                 scheduling=self.scheduling))]
        self.period = dg.StepPeriod()
        age = None if self.last_tick_wall is None else time.monotonic() - self.last_tick_wall
        freq = dg.input_status("frequency", age, v["frequency_timeout_s"], self.rejected_ticks.take(),
                               self.rejected_ticks.last_reason, rejected_total=self.rejected_ticks.total)
        if self.state_label == "unconfigured":
            freq = dg.Status(dg.OK, "not subscribed (unconfigured)", freq.values)
        out.append(("frequency input", freq))
        for g in self.gids:
            ms = ctrl.models.get(g)
            age_s = None
            if ms and ctrl.last_k is not None:
                age_s = ctrl.last_k * v["dt_s"] - self.model_stamp_ns.get(g, 0) * 1e-9
            st = dg.model_status(bool(ms), age_s, v["model_max_age_s"], self.rejected_models[g].take(),
                                 self.rejected_models[g].last_reason,
                                 alpha=f"{ms[0].alpha:.4g}" if ms else "-")
            if g in ctrl.stale_groups and st.level < dg.ERROR:
                st = dg.Status(dg.STALE, f"state stale (older than stale_after_s {ctrl.v['stale_after_s']:g} s): "
                                         "droop allocation", st.values)
            out.append((f"group_{g}", st))
        return out


def main(argv=None):
    def make(_argv):
        node = MpcNode()
        node.apply_thread_priority()
        return node
    sys.exit(run_node(make, NODE_NAME, MPC_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
