"""Central MPC node: every step, one P_ref per group from the SDMD models (wfc_ros.core.mpc).

A managed (lifecycle) node. Unconfigured it only declares its parameters; `configure`
creates its topics, `activate` starts commanding, `deactivate` stops it (the turbines fall
back to their local mode after their P_ref timeout), `cleanup` drops the topics again.
`autostart: true` configures and activates it at start-up.

Subscribes /grid/state (frequency; the step tick), /farm/group_<id>/state and
/farm/group_<id>/model (transient local). For step k (from the tick's stamp) it waits for
the tick and every group's state of step k, then publishes /farm/group_<id>/p_ref (stamped
t_k) and /mpc/status. A tick that repeats or precedes a step already taken, or whose
frequency is non-finite, inconsistent or out of range, is rejected and counted. The units of
a group (one, or one per turbine) share the group's model. Run:
  ros2 run wfc_ros mpc_node --ros-args --params-file mpc.yaml
  wfc lifecycle mpc configure && wfc lifecycle mpc activate      (or autostart: true)
Operators set `policy` (mpc | droop | mppt) and `kdf_pu_per_hz` at run time; the change
takes effect at the next step. Fallback to the droop allocation, flagged in the status: a
missing model, a stale measurement, a solver failure or an exceeded time budget.
/diagnostics (1 Hz): the controller, the frequency input, and each group's model and state.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from msg_schemas.msg import GridState, KoopmanModel, MpcStatus, PowerCommand, TurbineGroupState
from wfc_ros.core import diagnostics as dg
from wfc_ros.ros.identification_node import model_from_msg
from wfc_ros.core.mpc import MPC_PARAMS, FarmMpc
from wfc_ros.ros.node_util import (QOS_COMMAND, QOS_DATA, QOS_MODEL, Diagnostics, declare_params, from_time_msg,
                               run_node, set_thread_priority)
from wfc_ros.core.params import DT_S, Param, group_ids_param, spec

NODE_NAME = "mpc"
# States and ticks kept behind the newest: a replayed bag arrives in bursts in which ticks
# run ahead of states by tens of steps (a window of 8 lost the first steps of a replay).
KEEP_STEPS = 50
RUNTIME_PARAMS = {"policy", "kdf_pu_per_hz", "stale_after_s", "time_budget_s", "frequency_timeout_s",
                  "model_max_age_s"}

MPC_NODE_PARAMS = spec((
    DT_S,
    group_ids_param("turbine groups to allocate"),
    Param("autostart", False, "", "configure and activate at start-up (false: wait for a lifecycle manager)", "ROS 2 managed nodes"),
    Param("policy", "mpc", "", "farm policy: mpc (QP), droop (each unit -K_df delta_f), mppt (P_ref = P_MPPT)", "paper IV.B", choices=("mpc", "droop", "mppt")),
    Param("kdf_pu_per_hz", 0.2, "pu/Hz", "droop requirement K_df, per unit of each unit's rating", "paper IV.B", lo=0.0, hi=5.0),
    Param("stale_after_s", 0.35, "s", "a group state older than this (sim time) at the tick is stale: fallback", "our choice (3 steps)", lo=0.0),
    Param("p_rate_pu_per_s", 0.45, "pu/s", "P_ref rate limit used by the QP (the converter's)", "GE 2003", lo=0.0, lo_open=True),
    Param("model_wait_s", 10.0, "s", "wall time to wait for every model before joining the grid's tick", "our choice", lo=0.0),
    Param("frequency_timeout_s", 1.0, "s", "wall time without a frequency sample before the input is reported STALE", "our choice (10 steps)", lo=0.0, lo_open=True),
    Param("model_max_age_s", 300.0, "s", "a model older than this (sim time since its newest sample) is reported WARN", "our choice (half the 10 min window)", lo=0.0, lo_open=True),
    Param("thread_priority", 50, "", "SCHED_FIFO priority of the node process (executor: callbacks and the QP step; middleware threads); 0 = normal scheduling; refused without CAP_SYS_NICE or an rtprio limit: a warning, normal scheduling", "ros2_control controller_manager (same name and default)", lo=0, hi=99),
    Param("max_abs_delta_f_hz", 5.0, "Hz", "a frequency deviation beyond this is rejected as a bad measurement", "our choice (10 % of 50 Hz)", lo=0.0, lo_open=True),
), MPC_PARAMS)


def check_tick(msg: GridState, k: int, last_k: int | None, pending, max_abs_df: float) -> str:
    """Why a frequency sample for step k must not be used ('' = usable)."""
    df = msg.delta_f_hz
    if not all(math.isfinite(x) for x in (df, msg.frequency_hz, msg.f_ref_hz)):
        return "non-finite frequency"
    if abs(df) > max_abs_df:
        return f"|delta_f| {abs(df):.3g} Hz > {max_abs_df:g} Hz"
    if msg.f_ref_hz > 0 and abs(msg.frequency_hz - msg.f_ref_hz - df) > 1e-6:
        return (f"inconsistent: frequency_hz - f_ref_hz = {msg.frequency_hz - msg.f_ref_hz:.6g} Hz "
                f"but delta_f_hz = {df:.6g} Hz")
    if last_k is not None and k <= last_k:
        return f"step {k} is not after the last step taken ({last_k}): duplicated or out of order"
    if k in pending:
        return f"step {k} received twice: duplicated"
    return ""


class MpcNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, MPC_NODE_PARAMS, self.on_param_change)
        self.gids = list(v["group_ids"])
        self.pubs, self.status_pub, self.tick_sub = {}, None, None
        self._reset()
        self.rejected_ticks = dg.PeriodCounter()
        self.rejected_models = {g: dg.PeriodCounter() for g in self.gids}
        self.period = self._new_period()
        self.last_tick_wall = None
        self.frequency_silent = False
        self.scheduling = "unchanged (thread_priority is applied by the node's executable)"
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

    def _reset(self):
        self.models, self.model_stamp_ns = {}, {}
        self.pending_models: set = set()  # received, handed to the MPC after the next step
        self.states: dict[int, dict[int, TurbineGroupState]] = {g: {} for g in self.gids}
        self.ticks: dict[int, GridState] = {}
        self.mpc = None
        self.layout = None        # [(gid, n_units)] the FarmMpc was built for
        self.last_k = None        # last step taken
        self.warmed = False       # one warm-up solve done
        self.stale_groups: list = []

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self.pubs = {g: self.create_lifecycle_publisher(PowerCommand, f"/farm/group_{g}/p_ref", QOS_COMMAND)
                     for g in self.gids}
        self.status_pub = self.create_lifecycle_publisher(MpcStatus, "/mpc/status", QOS_DATA)
        self.subs = []
        for g in self.gids:
            self.subs.append(self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                                      lambda m, g=g: self.on_state(g, m), QOS_DATA))
            self.subs.append(self.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                                      lambda m, g=g: self.on_model(g, m), QOS_MODEL))
        self.t_configured = time.monotonic()
        self.join_timer = self.create_timer(0.05, self.maybe_join)
        self.get_logger().info("configured")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.get_logger().info("active: commanding P_ref")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.get_logger().warning("inactive: no P_ref is published; the turbines fall back to their "
                                  "local mode after their command timeout")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._drop_entities()
        self.get_logger().info("cleaned up")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._drop_entities()
        return TransitionCallbackReturn.SUCCESS

    def _drop_entities(self):
        for pub in list(self.pubs.values()) + ([self.status_pub] if self.status_pub else []):
            self.destroy_lifecycle_publisher(pub)
        for sub in getattr(self, "subs", []) + ([self.tick_sub] if self.tick_sub else []):
            self.destroy_subscription(sub)
        if getattr(self, "join_timer", None) is not None:
            self.destroy_timer(self.join_timer)
            self.join_timer = None
        self.pubs, self.status_pub, self.subs, self.tick_sub = {}, None, [], None
        self._reset()

    def _LifecycleNodeMixin__on_change_state(self, req, resp):
        # rclpy raises inside the service (and stops the executor) on a transition id that is
        # not available from the current state: refuse it instead.
        tid = req.transition.id
        if not req.transition.label and tid not in [t[0] for t in self._state_machine.available_transitions]:
            self.get_logger().warning(f"lifecycle transition {tid} is not available from "
                                      f"'{self._state_machine.current_state[1]}': refused")
            resp.success = False
            return resp
        return super()._LifecycleNodeMixin__on_change_state(req, resp)

    @property
    def state_label(self) -> str:
        return self._state_machine.current_state[1]

    @property
    def active(self) -> bool:
        return self.state_label == "active"

    # -- parameters -----------------------------------------------------------------------
    def on_param_change(self, new: dict):
        fixed = set(new) - RUNTIME_PARAMS
        if fixed:
            return f"{', '.join(sorted(fixed))}: fixed at start-up (restart the node to change)"
        if "time_budget_s" in new and self.mpc is not None:
            self.mpc.v["time_budget_s"] = new["time_budget_s"]
            if self.mpc._prob is not None:
                self.mpc._prob.update_settings(time_limit=new["time_budget_s"])
        for k, val in new.items():
            self.get_logger().info(f"{k} -> {val} (from the next step)")
        return None

    # -- inputs ---------------------------------------------------------------------------
    def maybe_join(self):
        """Subscribe to the tick once every model is in (or after model_wait_s)."""
        if self.tick_sub is not None:
            return
        if len(self.models) == len(self.gids) or time.monotonic() - self.t_configured > self.values["model_wait_s"]:
            if len(self.models) < len(self.gids):
                self.get_logger().warning(f"no model yet for groups {sorted(set(self.gids) - set(self.models))}: "
                                          "droop allocation until they arrive")
            self.tick_sub = self.create_subscription(GridState, "/grid/state", self.on_tick, QOS_DATA)
            self.join_timer.cancel()  # not in the way of the 10 Hz steps

    def on_model(self, gid: int, msg: KoopmanModel):
        try:
            m = model_from_msg(msg)
        except ValueError as exc:
            self.rejected_models[gid].add(1, str(exc))
            self.get_logger().warning(f"rejected model: {exc}")
            return
        self.models[gid] = m
        self.model_stamp_ns[gid] = from_time_msg(msg.header.stamp)
        self.pending_models.add(gid)
        if self.last_k is None or not self.active:
            self._apply_models()
        # else: applied right after the next step's P_ref is out, not in the way of a tick

    def _apply_models(self):
        """Hand the models received since the last call to the MPC (refactorises OSQP)."""
        if self.mpc is None or not self.pending_models:
            return
        for g in self.pending_models:
            self.mpc.set_model(self.unit_index[g], self.models[g])
        self.pending_models.clear()
        self.mpc.refresh()
        if not self.warmed and all(self.states[g] for g in self.gids):
            self._warm_up(self._latest_states())

    def on_state(self, gid: int, msg: TurbineGroupState):
        k = round(from_time_msg(msg.header.stamp) / (self.values["dt_s"] * 1e9))
        self.states[gid][k] = msg
        if self.mpc is None and all(self.states[g] for g in self.gids):
            latest = self._latest_states()
            self._ensure_mpc(latest)
            self.mpc.prepare()  # factorise before the first tick, if every model is in
            self._warm_up(latest)
        for old in [j for j in self.states[gid] if j < k - KEEP_STEPS]:
            del self.states[gid][old]
        self.try_step()

    def on_tick(self, msg: GridState):
        now = time.monotonic()
        if self.frequency_silent:
            self.get_logger().info(f"frequency samples resumed after {now - self.last_tick_wall:.1f} s")
            self.frequency_silent = False
        self.last_tick_wall = now
        k = round(from_time_msg(msg.header.stamp) / (self.values["dt_s"] * 1e9))
        why = check_tick(msg, k, self.last_k, self.ticks, self.values["max_abs_delta_f_hz"])
        if why:
            self.rejected_ticks.add(1, why)
            self.get_logger().warning(f"frequency sample rejected: {why}", throttle_duration_sec=1.0)
            return
        if not self.active:
            return
        self.ticks[k] = msg
        for old in [j for j in self.ticks if j < k - KEEP_STEPS]:
            del self.ticks[old]
        self.try_step()

    def watch_frequency(self):
        """Say once when the frequency input goes silent (no P_ref is computed without it)."""
        t = self.last_tick_wall
        if t is not None and not self.frequency_silent and time.monotonic() - t > self.values["frequency_timeout_s"]:
            self.frequency_silent = True
            self.get_logger().warning(f"no frequency sample for {self.values['frequency_timeout_s']:g} s: "
                                      "no P_ref is published; the turbines fall back to their local mode "
                                      "after their command timeout")

    # -- diagnostics ----------------------------------------------------------------------
    def diagnostics(self) -> list:
        p, v = self.period, self.values
        step_ms = np.array(p["step_s"]) * 1e3
        out = [("controller", dg.controller_status(
            self.active, self.state_label, p["steps"], p["fallbacks"], p["reasons"], p["saturated"],
            policy=v["policy"], kdf_pu_per_hz=v["kdf_pu_per_hz"], last_step=self.last_k,
            scheduling=self.scheduling,
            step_time_median_ms=f"{np.median(step_ms):.2f}" if step_ms.size else "-",
            step_time_max_ms=f"{step_ms.max():.2f}" if step_ms.size else "-"))]
        self.period = self._new_period()
        age = None if self.last_tick_wall is None else time.monotonic() - self.last_tick_wall
        freq = dg.input_status("frequency", age, v["frequency_timeout_s"], self.rejected_ticks.take(),
                               self.rejected_ticks.last_reason, rejected_total=self.rejected_ticks.total)
        if self.state_label == "unconfigured":
            freq = dg.Status(dg.OK, "not subscribed (unconfigured)", freq.values)
        out.append(("frequency input", freq))
        now_k = self.last_k
        for g in self.gids:
            age_s = None
            if g in self.models and now_k is not None:
                age_s = now_k * v["dt_s"] - self.model_stamp_ns[g] * 1e-9
            st = dg.model_status(g in self.models, age_s, v["model_max_age_s"], self.rejected_models[g].take(),
                                 self.rejected_models[g].last_reason,
                                 alpha=f"{self.models[g].alpha:.4g}" if g in self.models else "-")
            if g in self.stale_groups and st.level < dg.ERROR:
                st = dg.Status(dg.STALE, f"state stale (older than stale_after_s {v['stale_after_s']:g} s): "
                                         "droop allocation", st.values)
            out.append((f"group_{g}", st))
        return out

    # -- one step -------------------------------------------------------------------------
    def try_step(self):
        if not self.active:
            return
        for k in sorted(self.ticks):
            if all(k in self.states[g] for g in self.gids):
                tick = self.ticks.pop(k)
                self.stale_groups = []
                self.step(k, tick, {g: self.states[g][k] for g in self.gids}, stale="")
            else:
                # give up on a step whose state is older than the staleness limit
                latest = {g: max(self.states[g]) if self.states[g] else None for g in self.gids}
                dt = self.values["dt_s"]
                if all(latest[g] is not None for g in self.gids) and all(
                        latest[g] >= k or (k - latest[g]) * dt > self.values["stale_after_s"] for g in self.gids):
                    tick = self.ticks.pop(k)
                    missing = [g for g in self.gids if k not in self.states[g]]
                    self.stale_groups = missing
                    self.step(k, tick, {g: self.states[g][latest[g]] for g in self.gids},
                              stale=f"stale measurement from groups {missing}")

    def _ensure_mpc(self, states):
        layout = [(g, len(states[g].omega_r_pu)) for g in self.gids]
        if self.layout == layout:
            return
        w, pmin, pmax, omin, omax = [], [], [], [], []
        self.unit_index = {}
        i = 0
        for g, n in layout:
            s = states[g]
            self.unit_index[g] = list(range(i, i + n))
            i += n
            w += [s.rated_power_mw] * n
            pmin += [s.p_min_pu] * n
            pmax += [s.p_max_pu] * n
            omin += [s.omega_min_pu] * n
            omax += [s.omega_max_pu] * n
        v = self.values
        self.mpc = FarmMpc(w, pmin, pmax, omin, omax, v["p_rate_pu_per_s"] * v["dt_s"], v, v["dt_s"])
        self.layout = layout
        for g, m in self.models.items():
            self.mpc.set_model(self.unit_index[g], m)
        self.pending_models.clear()
        self.mpc.prepare()

    @staticmethod
    def _new_period() -> dict:
        """Step counts of one diagnostics period."""
        return {"steps": 0, "fallbacks": 0, "saturated": 0, "reasons": set(), "step_s": []}

    def _latest_states(self) -> dict:
        return {g: self.states[g][max(self.states[g])] for g in self.gids}

    def _stacked(self, states):
        """omega, wind, P_MPPT and applied P_ref of every unit, groups in group_ids order."""
        return tuple(np.concatenate([np.asarray(getattr(states[g], f), float) for g in self.gids])
                     for f in ("omega_r_pu", "wind_speed_mps", "p_mppt_pu", "p_ref_pu"))

    def _warm_up(self, states):
        """One solve on the first measurements (delta_f = 0, not published): the first real
        step then starts warm instead of from zero (a cold start of 150 units took > 50 ms)."""
        if self.mpc is None or not self.mpc.ready or self.values["policy"] != "mpc":
            return
        self.warmed = True
        r = self.mpc.step(*self._stacked(states), 0.0, self.values["kdf_pu_per_hz"])
        self.get_logger().info(f"warm-up solve: {r.status}, {r.iterations} iterations, {r.solve_s * 1e3:.1f} ms")

    def step(self, k: int, tick: GridState, states: dict, stale: str):
        t0 = time.perf_counter()
        self._ensure_mpc(states)
        v = self.values
        omega, wind, pm, pref = self._stacked(states)
        df = float(tick.delta_f_hz)
        kdf = v["kdf_pu_per_hz"]
        policy = v["policy"]
        mpc = self.mpc
        if policy == "mppt":
            res = mpc.allocate_baseline("mppt", pm, df, kdf)
        elif policy == "droop" or stale:
            res = mpc.allocate_baseline("droop", pm, df, kdf, stale)
        else:
            res = mpc.step(omega, wind, pm, pref, df, kdf)
        res = mpc.make_safe(res, pm)  # never command a non-finite or out-of-bounds value
        p = res.p_ref_pu
        stamp = tick.header.stamp
        for g in self.gids:
            cmd = PowerCommand()
            cmd.header.stamp = stamp
            cmd.group_id = g
            cmd.p_ref_pu = p[self.unit_index[g]].tolist()
            cmd.source = f"mpc:{policy}" + (":fallback" if res.fallback else "")
            self.pubs[g].publish(cmd)
        st = MpcStatus()
        st.header.stamp = stamp
        st.step = k
        st.policy = policy
        st.kdf_pu_per_hz = kdf
        st.delta_f_hz = df
        st.solver_status = res.status
        st.iterations = res.iterations
        st.solve_time_s = res.solve_s
        st.step_time_s = time.perf_counter() - t0
        st.objective = res.objective
        st.droop_tracking_error_pu = res.tracking_error_pu
        st.fallback = bool(res.fallback)
        st.fallback_reason = res.fallback
        st.saturated = res.saturated
        st.units = len(p)
        self.status_pub.publish(st)
        self.last_k = k
        self._apply_models()
        per = self.period
        per["steps"] += 1
        per["fallbacks"] += bool(res.fallback)
        per["saturated"] += bool(res.saturated)
        per["step_s"].append(st.step_time_s)
        if res.fallback:
            per["reasons"].add(res.fallback.split(":")[0])
            self.get_logger().warning(f"step {k}: fallback to droop allocation: {res.fallback}",
                                      throttle_duration_sec=1.0)


def main(argv=None):
    def make(_argv):
        node = MpcNode()
        node.apply_thread_priority()
        return node
    sys.exit(run_node(make, NODE_NAME, MPC_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
