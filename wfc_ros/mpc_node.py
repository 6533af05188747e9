"""Central MPC node: every step, one P_ref per group from the SDMD models (wfc_ros.mpc).

Subscribes /grid/state (frequency; the step tick), /farm/group_<id>/state and
/farm/group_<id>/model (transient local). For step k it waits for the tick and every
group's state of step k, then publishes /farm/group_<id>/p_ref (stamped t_k) and
/mpc/status. The units of a group (one, or one per turbine) share the group's model.
Run:
  ros2 run wfc_ros mpc_node --ros-args --params-file mpc.yaml
Operators set `policy` (mpc | droop | mppt) and `kdf_pu_per_hz` at run time; the change
takes effect at the next step. Fallback to the droop allocation, flagged in the status: a
missing model, a stale measurement, a solver failure or an exceeded time budget.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node

from msg_schemas.msg import GridState, KoopmanModel, MpcStatus, PowerCommand, TurbineGroupState
from wfc_ros.identification_node import model_from_msg
from wfc_ros.mpc import MPC_PARAMS, FarmMpc
from wfc_ros.node_util import QOS_COMMAND, QOS_DATA, QOS_MODEL, declare_params, from_time_msg, run_node
from wfc_ros.params import DT_S, Param, group_ids_param, spec

NODE_NAME = "mpc"

MPC_NODE_PARAMS = spec((
    DT_S,
    group_ids_param("turbine groups to allocate"),
    Param("policy", "mpc", "", "farm policy: mpc (QP), droop (each unit -K_df delta_f), mppt (P_ref = P_MPPT)", "paper IV.B", choices=("mpc", "droop", "mppt")),
    Param("kdf_pu_per_hz", 0.2, "pu/Hz", "droop requirement K_df, per unit of each unit's rating", "paper IV.B", lo=0.0, hi=5.0),
    Param("stale_after_s", 0.35, "s", "a group state older than this (sim time) at the tick is stale: fallback", "our choice (3 steps)", lo=0.0),
    Param("p_rate_pu_per_s", 0.45, "pu/s", "P_ref rate limit used by the QP (the converter's)", "GE 2003", lo=0.0, lo_open=True),
    Param("model_wait_s", 10.0, "s", "wall time to wait for every model before joining the grid's tick", "our choice", lo=0.0),
), MPC_PARAMS)


class MpcNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, MPC_NODE_PARAMS, self.on_param_change)
        self.gids = list(v["group_ids"])
        self.models = {}
        self.states: dict[int, dict[int, TurbineGroupState]] = {g: {} for g in self.gids}
        self.ticks: dict[int, GridState] = {}
        self.mpc = None
        self.layout = None        # [(gid, n_units)] the FarmMpc was built for
        self.pubs = {g: self.create_publisher(PowerCommand, f"/farm/group_{g}/p_ref", QOS_COMMAND) for g in self.gids}
        self.status_pub = self.create_publisher(MpcStatus, "/mpc/status", QOS_DATA)
        for g in self.gids:
            self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                     lambda m, g=g: self.on_state(g, m), QOS_DATA)
            self.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                     lambda m, g=g: self.on_model(g, m), QOS_MODEL)
        self.tick_sub = None
        self.t_created = time.monotonic()
        self.create_timer(0.05, self.maybe_join)

    # -- parameters -----------------------------------------------------------------------
    def on_param_change(self, new: dict):
        fixed = set(new) - {"policy", "kdf_pu_per_hz", "stale_after_s", "time_budget_s"}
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
        if len(self.models) == len(self.gids) or time.monotonic() - self.t_created > self.values["model_wait_s"]:
            if len(self.models) < len(self.gids):
                self.get_logger().warning(f"no model yet for groups {sorted(set(self.gids) - set(self.models))}: "
                                          "droop allocation until they arrive")
            self.tick_sub = self.create_subscription(GridState, "/grid/state", self.on_tick, QOS_DATA)

    def on_model(self, gid: int, msg: KoopmanModel):
        try:
            m = model_from_msg(msg)
        except ValueError as exc:
            self.get_logger().warning(f"rejected model: {exc}")
            return
        self.models[gid] = m
        if self.mpc is not None:
            for i in self.unit_index[gid]:
                self.mpc.set_model(i, m)
            self.mpc.refresh()

    def on_state(self, gid: int, msg: TurbineGroupState):
        k = round(from_time_msg(msg.header.stamp) / (self.values["dt_s"] * 1e9))
        self.states[gid][k] = msg
        if self.mpc is None and all(self.states[g] for g in self.gids):
            self._ensure_mpc({g: self.states[g][max(self.states[g])] for g in self.gids})
            self.mpc.prepare()  # factorise before the first tick, if every model is in
        for old in [j for j in self.states[gid] if j < k - 50]:
            del self.states[gid][old]
        self.try_step()

    def on_tick(self, msg: GridState):
        self.ticks[int(msg.step)] = msg
        for old in [j for j in self.ticks if j < int(msg.step) - 50]:
            del self.ticks[old]
        self.try_step()

    # -- one step -------------------------------------------------------------------------
    def try_step(self):
        for k in sorted(self.ticks):
            if all(k in self.states[g] for g in self.gids):
                tick = self.ticks.pop(k)
                self.step(k, tick, {g: self.states[g][k] for g in self.gids}, stale="")
            else:
                # give up on a step whose state is older than the staleness limit
                latest = {g: max(self.states[g]) if self.states[g] else None for g in self.gids}
                dt = self.values["dt_s"]
                if all(latest[g] is not None for g in self.gids) and all(
                        latest[g] >= k or (k - latest[g]) * dt > self.values["stale_after_s"] for g in self.gids):
                    tick = self.ticks.pop(k)
                    missing = [g for g in self.gids if k not in self.states[g]]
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
            for j in self.unit_index[g]:
                self.mpc.set_model(j, m)
        self.mpc.prepare()

    def step(self, k: int, tick: GridState, states: dict, stale: str):
        t0 = time.perf_counter()
        self._ensure_mpc(states)
        v = self.values
        cat = lambda f: np.concatenate([np.asarray(getattr(states[g], f), float) for g in self.gids])  # noqa: E731
        omega, wind, pm, pref = cat("omega_r_pu"), cat("wind_speed_mps"), cat("p_mppt_pu"), cat("p_ref_pu")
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
        if res.fallback:
            self.get_logger().warning(f"step {k}: fallback to droop allocation: {res.fallback}",
                                      throttle_duration_sec=1.0)


def main(argv=None):
    sys.exit(run_node(lambda a: MpcNode(), NODE_NAME, MPC_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
