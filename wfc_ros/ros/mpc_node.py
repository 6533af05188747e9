"""Central MPC node: the farm controller (wfc_ros.core.controller) on the graph's topics.

A managed (lifecycle) node: `configure` creates its topics, `activate` starts commanding,
`deactivate` stops it (the turbines fall back to their local mode after their P_ref timeout);
`autostart: true` does both at start-up. Subscribes /grid/state (the step tick),
/farm/group_<id>/state and /farm/group_<id>/model; publishes /farm/group_<id>/p_ref and
/mpc/status, and /diagnostics at 1 Hz. Run:
  ros2 run wfc_ros mpc_node --ros-args --params-file mpc.yaml -p autostart:=true
"""
from __future__ import annotations

import sys
import time

from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from msg_schemas.msg import GridState, IdentificationProgress, KoopmanModel, MpcStatus, PowerCommand, TurbineGroupState
from wfc_ros.core.controller import MPC_NODE_PARAMS, MPC_NODE_RUNTIME_PARAMS, RUNTIME_SETTINGS, FarmController
from wfc_ros.core.models import load_model
from wfc_ros.ros.convert import (command_msg, command_source, from_time_msg, group_state, model_from_msg,
                                 progress_from_msg, status_msg, step_of)
from wfc_ros.ros.node_util import (QOS_COMMAND, QOS_DATA, QOS_MODEL, QOS_PROGRESS, Diagnostics, declare_params, offered, counted,
                                   apply_thread_priority, guard_lifecycle_service, run_node)

NODE_NAME = "mpc"


class MpcNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, MPC_NODE_PARAMS, self.on_param_change, MPC_NODE_RUNTIME_PARAMS)
        self.gids = list(v["group_ids"])
        self.pubs, self.status_pub, self.subs, self.tick_sub, self.join_timer = {}, None, [], None, None
        self.joined = False
        self.ctrl = FarmController(v, self.get_logger().info)
        self.state_label = "unconfigured"   # set by the transition callbacks below
        self.last_tick_wall, self.frequency_silent = None, False
        self.scheduling = "unchanged (thread_priority is applied by the node's executable)"
        guard_lifecycle_service(self)
        self.diag = Diagnostics(self, self.diagnostics, hardware_id="wind_farm_controller")
        self.create_timer(0.25, self.watch_frequency)
        if v["wait_for_identification"]:
            self.create_timer(0.05, self.watch_identification)
        if v["autostart"]:
            self.trigger_configure()
            self.trigger_activate()
        else:
            self.get_logger().info("unconfigured: waiting for configure and activate "
                                   "(wfc lifecycle mpc configure|activate, or autostart: true)")

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self.pubs = {g: counted(self.create_lifecycle_publisher(PowerCommand, f"/farm/group_{g}/p_ref", offered(QOS_COMMAND)))
                     for g in self.gids}
        self.status_pub = counted(self.create_lifecycle_publisher(MpcStatus, "/mpc/status", offered(QOS_DATA)))
        for g in self.gids:
            self.subs.append(self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                                      lambda m, g=g: self.on_state(g, m), QOS_DATA))
            self.subs.append(self.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                                      lambda m, g=g: self.on_model(g, m), QOS_MODEL))
        if self.values["wait_for_identification"]:
            self.subs.append(self.create_subscription(IdentificationProgress, "/identification/progress",
                                                      self.on_progress, QOS_PROGRESS))
        files = [f for f in self.values["initial_model_files"] if f]
        if files and len(files) != len(self.gids):
            self.get_logger().error(f"initial_model_files has {len(files)} entries, group_ids {len(self.gids)}: ignored")
            files = []
        for g, f in zip(self.gids, files):
            try:
                why = self.ctrl.add_model(g, load_model(f), -1.0)  # older than any online model
            except ValueError as exc:
                self.ctrl.reject_model(g, why := str(exc))
            if why:
                self.get_logger().warning(f"initial model of group {g} rejected: {why}")
        # the tick is subscribed now, so that DDS matches it while the models arrive; it is
        # used once every model is in (or after model_wait_s): maybe_join
        self.joined = self.commanded = False
        self.tick_sub = self.create_subscription(GridState, "/grid/state", self.on_tick_sample, QOS_DATA)
        self.t_configured = time.monotonic()
        self.join_timer = self.create_timer(0.05, self.maybe_join)
        wait = self.values["model_wait_s"]
        self.get_logger().info("configured" + ("" if self.ctrl.has_all_models() or not wait else
                                               f": /grid/state is used once every group's model is in, or {wait:g} s "
                                               "from now (a group without one gets its local droop share)"))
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
        self.state_label = label
        return TransitionCallbackReturn.SUCCESS

    def _drop_entities(self):
        for pub in list(self.pubs.values()) + ([self.status_pub] if self.status_pub else []):
            self.destroy_lifecycle_publisher(pub)
        for sub in self.subs + ([self.tick_sub] if self.tick_sub else []):
            self.destroy_subscription(sub)
        if self.join_timer is not None:
            self.destroy_timer(self.join_timer)
        self.pubs, self.status_pub, self.subs, self.tick_sub, self.join_timer = {}, None, [], None, None
        self.joined = False
        self.ctrl = FarmController(self.values, self.get_logger().info)

    @property
    def active(self) -> bool:
        return self.state_label == "active"

    # -- parameters -----------------------------------------------------------------------
    def on_param_change(self, new: dict):
        self.ctrl.set_settings(**{k: x for k, x in new.items() if k in RUNTIME_SETTINGS})
        for k, val in new.items():
            self.get_logger().info(f"{k} -> {val} (from the next step)")
        return None

    # -- inputs ---------------------------------------------------------------------------
    def maybe_join(self):
        """Use the ticks once every model is in (or after model_wait_s)."""
        if self.joined:
            return
        if self.ctrl.has_all_models() or time.monotonic() - self.t_configured > self.values["model_wait_s"]:
            missing = self.ctrl.groups_without_model()
            if missing:
                self.get_logger().warning(f"no model yet for groups {missing}: each gets its local droop share "
                                          "until its model arrives")
            self.get_logger().info(f"joined the control loop {time.monotonic() - self.t_configured:.2f} s after "
                                   "configure")
            self.joined = True
            self.join_timer.cancel()  # not in the way of the 10 Hz steps

    def on_model(self, gid: int, msg: KoopmanModel):
        self.ctrl.model_arrived(gid, from_time_msg(msg.header.stamp))
        try:
            m = model_from_msg(msg)
        except ValueError as exc:
            self.ctrl.reject_model(gid, str(exc))
            self.get_logger().warning(f"rejected model: {exc}")
            return
        stamp_s = from_time_msg(msg.header.stamp) * 1e-9
        why = self.ctrl.add_model(gid, m, stamp_s)
        if why:
            self.get_logger().warning(f"rejected model: group {gid}: {why}; the QP keeps the previous one")
            return
        queued, k = self.ctrl.pending.get(gid), self.ctrl.last_k
        after = f", in the QP after step {queued[-1][0]} (now step {k})" if queued and k is not None else ""
        self.get_logger().info(f"group {gid}: model of the sample at {stamp_s:.1f} s taken{after}")
        if not self.active:
            self.ctrl.apply_models()
        self.try_step()

    def on_progress(self, msg: IdentificationProgress):
        self.ctrl.add_ident_progress(*progress_from_msg(msg))
        self.try_step()

    def watch_identification(self):
        """wait_for_identification: a step held longer than identification_wait_s is taken
        without the identifier (the next progress message resumes the wait)."""
        k = self.ctrl.release_if_held_over(self.values["identification_wait_s"])
        if k is not None:
            self.get_logger().warning(f"step {k}: no word from the identification node for "
                                      f"{self.values['identification_wait_s']:g} s: stepping without it",
                                      throttle_duration_sec=5.0)
            self.try_step()

    def on_state(self, gid: int, msg: TurbineGroupState):
        why = self.ctrl.add_state(gid, step_of(msg.header.stamp, self.values["dt_s"]), group_state(msg))
        if why:
            self.get_logger().warning(f"state of group {gid} rejected: {why}", throttle_duration_sec=1.0)
            return
        self.try_step()

    def on_tick_sample(self, msg: GridState):
        """/grid/state, subscribed at configure: used once joined (maybe_join)."""
        if not self.joined:
            self.maybe_join()
            if not self.joined:
                return  # models still on their way
        self.on_tick(msg)

    def on_tick(self, msg: GridState):
        now = time.monotonic()
        if self.frequency_silent:
            self.get_logger().info(f"frequency samples resumed after {now - self.last_tick_wall:.1f} s")
            self.frequency_silent = False
        self.last_tick_wall = now
        k = step_of(msg.header.stamp, self.values["dt_s"])
        why = self.ctrl.check_tick(k, msg.frequency_hz, msg.f_ref_hz, msg.delta_f_hz)
        if why:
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
        skipped = self.ctrl.skipped_steps.total
        for step in self.ctrl.take_steps():
            if self.ctrl.skipped_steps.total > skipped:
                self.get_logger().warning(f"{self.ctrl.skipped_steps.total - skipped} step(s) skipped: the plant had "
                                          f"moved on (this node was held up); commanding step {step.k}")
                skipped = self.ctrl.skipped_steps.total  # a new model reaches the QP after the P_ref is out
            for g in self.gids:
                self.pubs[g].publish(command_msg(g, step.p_ref_pu[g], step.stamp, command_source(step)))
            st = status_msg(step, step.stamp, time.perf_counter() - step.t0)
            self.status_pub.publish(st)
            if not self.commanded:
                self.commanded = True
                self.get_logger().info(f"first P_ref (step {step.k}) {time.monotonic() - self.t_configured:.2f} s "
                                       "after configure")
            self.ctrl.record(step, st.step_time_s)
            if step.result.fallback:
                self.get_logger().warning(f"step {step.k}: fallback to droop allocation: {step.result.fallback}",
                                          throttle_duration_sec=1.0)

    def diagnostics(self) -> list:
        age = None if self.last_tick_wall is None else time.monotonic() - self.last_tick_wall
        return self.ctrl.statuses(self.active, self.state_label, age, self.values["frequency_timeout_s"],
                                  self.values["model_max_age_s"], scheduling=self.scheduling)


def main(argv=None):
    def make(_argv):
        node = MpcNode()
        node.scheduling = apply_thread_priority(node, node.values["thread_priority"])
        return node
    sys.exit(run_node(make, NODE_NAME, MPC_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
