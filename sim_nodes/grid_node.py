"""Grid node: system frequency, and the lock-step master of the simulated graph.

Publishes /grid/state (msg_schemas/GridState) and /clock. Step k is taken when every
group's state for t_k+1 has arrived (or, after ``step_timeout_s`` of wall time, with the
missing groups' last power held and listed in ``groups_missing``). /diagnostics at 1 Hz:
WARN while waiting for the groups or when a group's state was missing, ERROR when the
start-up timed out.
"""
from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from msg_schemas.msg import GridState, TurbineGroupState
from sim_nodes.grid_andes import make_grid
from sim_nodes.scenario import GRID_NODE_PARAMS
from wfc_ros.core import diagnostics as dg
from wfc_ros.core.params import ParamError
from wfc_ros.ros.convert import from_time_msg, to_time_msg
from sim_nodes.ticks import EndWait, group_state_problem
from wfc_ros.ros.node_util import QOS_DATA, Diagnostics, counted, declare_params, deliver_pending, offered, run_node

NODE_NAME = "grid"


class GridNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, GRID_NODE_PARAMS)
        self.dt_ns = int(round(v["dt_s"] * 1e9))
        self.k_end = int(round(v["duration_s"] / v["dt_s"])) if v["duration_s"] > 0 else None
        try:
            self.grid = make_grid(v)
        except ValueError as exc:
            raise ParamError(f"node '{self.get_name()}': {exc}") from None
        self.pub_state = counted(self.create_publisher(GridState, "/grid/state", offered(QOS_DATA)))
        self.pub_clock = counted(self.create_publisher(Clock, "/clock", offered(QOS_DATA)))
        self.groups = list(v["group_ids"])
        self.latest: dict[int, TurbineGroupState] = {}   # newest state per group
        self.power_mw: dict[int, float] = {}             # last mean power per group
        for gid in self.groups:
            self.create_subscription(TurbineGroupState, f"/farm/group_{gid}/state",
                                     lambda m, g=gid: self.on_state(g, m), QOS_DATA)
        self.k = None  # steps taken; None until started
        self.wait_since = time.monotonic()
        self.t_start_wall = None
        self.settle_since = None
        self.done = False
        self.end_wait = None   # after the last step: when the run may end
        self.exit_code = 0
        self.create_timer(0.005, self.poll)
        self.missing_steps = dg.PeriodCounter()
        self.states_ignored = dg.PeriodCounter()
        Diagnostics(self, self.diagnostics, hardware_id="grid")
        self.get_logger().info(f"waiting for groups {self.groups}")

    def on_state(self, gid: int, msg: TurbineGroupState):
        held = self.latest.get(gid)
        why = group_state_problem(gid, msg.group_id, msg.p_e_pu, msg.p_e_mean_pu, from_time_msg(msg.header.stamp),
                                  None if held is None else from_time_msg(held.header.stamp))
        if why:
            self.states_ignored.add(1, f"group {gid}: {why}")
            self.get_logger().warning(f"state of group {gid} ignored: {why}", throttle_duration_sec=1.0)
            return
        self.latest[gid] = msg
        self.try_advance()

    @staticmethod
    def group_power_mw(msg: TurbineGroupState, field: str = "p_e_mean_pu") -> float:
        return float(sum(getattr(msg, field))) * msg.rated_power_mw

    def arrived(self, k: int) -> list[int]:
        want = k * self.dt_ns
        return [g for g in self.groups
                if g in self.latest and from_time_msg(self.latest[g].header.stamp) == want]

    def poll(self):
        self.try_advance(timer=True)

    def try_advance(self, timer: bool = False):
        if self.done or self.end_wait is not None:
            self.linger()
            return
        v = self.values
        now = time.monotonic()
        if self.k is None:  # start: every group's initial state and enough subscribers
            ready = self.arrived(0)
            enough = len(ready) == len(self.groups) and self.pub_state.get_subscription_count() >= v["min_subscribers"]
            if enough and self.settle_since is None:
                self.settle_since = now  # matched on our side; give the readers time to match on theirs
            if not enough:
                self.settle_since = None
            if enough and now - self.settle_since >= v["startup_settle_s"]:
                p0 = sum(self.group_power_mw(self.latest[g], "p_e_pu") for g in self.groups)
                try:
                    self.grid.initialise(p0)
                except (RuntimeError, ValueError) as exc:
                    self.get_logger().error(f"the grid could not start: {exc}")
                    self.done, self.exit_code = True, 1
                    return
                self.power_mw = {g: self.group_power_mw(self.latest[g], "p_e_pu") for g in self.groups}
                self.k = 0
                self.t_start_wall = time.monotonic()   # after the grid's own start-up (ANDES: about 1 s)
                self.get_logger().info(f"start: wind {p0:.1f} MW, load {self.grid.p_load0_mw:.1f} MW, "
                                       f"hydro rating {self.grid.s_hydro_mw:.1f} MW")
                self.publish([])
            elif now - self.wait_since > v["startup_timeout_s"]:
                missing = sorted(set(self.groups) - set(ready))
                self.get_logger().error(f"no initial state from groups {missing} after "
                                        f"{v['startup_timeout_s']} s; stopping")
                self.done, self.exit_code = True, 1
            return
        if v["real_time"] and now < self.t_start_wall + (self.k + 1) * v["dt_s"]:
            return
        ready = self.arrived(self.k + 1)
        missing = [g for g in self.groups if g not in ready]
        if missing and now - self.wait_since < v["step_timeout_s"]:
            return
        for g in ready:
            self.power_mw[g] = self.group_power_mw(self.latest[g])
        if missing:
            self.missing_steps.add(1, f"groups {missing}")
            self.get_logger().warning(f"step {self.k}: no state from groups {missing}; holding their power")
        self.grid.integrate(v["dt_s"], sum(self.power_mw.values()))
        self.k += 1
        self.publish(missing)

    def publish(self, missing):
        ns = self.k * self.dt_ns
        stamp = to_time_msg(ns)
        self.pub_clock.publish(Clock(clock=stamp))
        m = GridState()
        m.header.stamp = stamp
        g = self.grid
        m.frequency_hz = g.frequency_hz
        m.f_ref_hz = g.v["f_ref_hz"]
        m.delta_f_hz = g.delta_f_hz
        m.rocof_hz_per_s = g.rocof_hz_per_s
        m.p_load_mw = g.p_load_mw(g.t, g.w)
        m.p_hydro_mw = g.p_hydro_mw
        m.p_wind_mw = g.p_wind_mw
        m.step = self.k
        m.groups_missing = [int(x) for x in missing]
        self.pub_state.publish(m)
        self.wait_since = time.monotonic()
        if self.k_end is not None and self.k >= self.k_end:
            self.get_logger().info(f"reached {self.values['duration_s']} s of simulated time")
            self.end_wait = EndWait(time.monotonic(), self.values["end_wait_max_s"])

    def diagnostics(self) -> list:
        g, v = self.grid, self.values
        if self.k is None:
            ready = self.arrived(0)
            waiting = sorted(set(self.groups) - set(ready))
            values = {"groups_ready": str(ready), "subscribers": self.pub_state.get_subscription_count()}
            if self.exit_code:
                return [("frequency", dg.Status(dg.ERROR, f"start-up timed out: no initial state from groups {waiting}",
                                                values))]
            return [("frequency", dg.Status(dg.WARN, f"waiting for groups {waiting} and {v['min_subscribers']} "
                                                     "subscribers", values))]
        values = {"sim_time_s": f"{self.k * v['dt_s']:.1f}", "step": self.k,
                  "frequency_hz": f"{g.frequency_hz:.4f}", "delta_f_hz": f"{g.delta_f_hz:.4f}",
                  "p_wind_mw": f"{g.p_wind_mw:.2f}"}
        n = self.missing_steps.take()
        if n:
            return [("frequency", dg.Status(dg.WARN, f"{n} step(s) without every group's state "
                                                     f"({self.missing_steps.last_reason}): their power was held", values))]
        n = self.states_ignored.take()
        if n:
            return [("frequency", dg.Status(dg.WARN, f"{n} group state(s) ignored in the last period "
                                                     f"({self.states_ignored.last_reason})", values))]
        done = self.end_wait is not None
        return [("frequency", dg.Status(dg.OK, "finished" if done else "running", values))]

    def linger(self):
        """After the last step: stay up until the readers have caught up (ticks.EndWait)."""
        if self.end_wait is None or self.done:
            return
        readers = self.pub_state.get_subscription_count()
        acked = deliver_pending(self, 0.0)   # every reliable publisher, without waiting
        verdict = self.end_wait.decide(time.monotonic(), readers >= self.values["min_subscribers"] and acked)
        if verdict == "timeout":
            self.get_logger().warning(
                f"ending {self.values['end_wait_max_s']:g} s after the last step with {readers} reader(s) of "
                f"/grid/state (min_subscribers {self.values['min_subscribers']})"
                + ("" if acked else ", not every sample acknowledged"))
        self.done = verdict != "wait"


def main(argv=None):
    sys.exit(run_node(lambda a: GridNode(), NODE_NAME, GRID_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
