"""Fault injector node: one misbehaving DDS participant, for `wfc chaos` (issue 16).

It follows /grid/state and, from step ``at_step`` for ``steps`` steps, plays one fault:

- ``p_ref_jump``: a second writer on group ``group_id``'s P_ref topic, every unit at p_min
  then p_max, step after step (with the contract's deadline, so it matches);
- ``p_ref_wrong_group``: the same, on that topic but for another group (``group_id`` + 1);
- ``state_nan``: a copy of the group's state, stamped as it, with NaN and inf in it;
- ``frequency_garbage``: a second /grid/state writer sending, in turn, NaN, an impossible
  deviation, inconsistent fields, a duplicate, an old step and a step from the future;
- ``bad_model``: a copy of the group's latest model with an unstable A (every eigenvalue
  times 1.5), stamped now, its spectral_radius field left as it was.

What it published is logged at exit ("published: {...}"), as every node does. Run:
  ros2 run wfc_ros fault_node --ros-args -p fault:=p_ref_jump -p group_id:=1 -p at_step:=30
"""
from __future__ import annotations

import copy
import sys

import numpy as np
from rclpy.node import Node

from msg_schemas.msg import GridState, KoopmanModel, PowerCommand, TurbineGroupState
from wfc_ros.core.params import Param, spec
from wfc_ros.ros.convert import to_time_msg
from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DATA, QOS_MODEL, counted, declare_params, offered, run_node

NODE_NAME = "fault"
FAULTS = ("p_ref_jump", "p_ref_wrong_group", "state_nan", "frequency_garbage", "bad_model")

FAULT_NODE_PARAMS = spec((
    Param("fault", "p_ref_jump", "", "the fault to play", "issue 16", choices=FAULTS),
    Param("group_id", 1, "", "the group it is aimed at", "issue 16", lo=1),
    Param("at_step", 30, "", "first step of the fault (the grid's step counter)", "issue 16", lo=0),
    Param("steps", 20, "", "how many steps it lasts", "issue 16", lo=1),
    Param("dt_s", 0.1, "s", "control step (for stamps)", "paper IV.A", lo=0.0, lo_open=True),
))


class FaultNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, FAULT_NODE_PARAMS, lambda new: "restart the fault node to change it")
        g = v["group_id"]
        self.fault, self.first, self.last = v["fault"], v["at_step"], v["at_step"] + v["steps"] - 1
        self.done = False
        self.state = None   # the group's latest state
        self.model = None   # the group's latest model
        self.k = None       # the grid's latest step
        self.create_subscription(GridState, "/grid/state", self.on_tick, QOS_DATA)
        self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state", self.on_state, QOS_DATA)
        self.create_subscription(KoopmanModel, f"/farm/group_{g}/model", self.on_model, QOS_MODEL)
        topic = {"p_ref_jump": (PowerCommand, f"/farm/group_{g}/p_ref", offered(QOS_COMMAND)),
                 "p_ref_wrong_group": (PowerCommand, f"/farm/group_{g}/p_ref", offered(QOS_COMMAND)),
                 "state_nan": (TurbineGroupState, f"/farm/group_{g}/state", offered(QOS_DATA)),
                 "frequency_garbage": (GridState, "/grid/state", offered(QOS_DATA)),
                 "bad_model": (KoopmanModel, f"/farm/group_{g}/model", QOS_MODEL)}[self.fault]
        self.pub = counted(self.create_publisher(*topic))
        self.get_logger().info(f"{self.fault} on group {g} from step {self.first} to {self.last}")

    def on_state(self, msg: TurbineGroupState):
        if not np.all(np.isfinite(msg.omega_r_pu)):
            return  # our own copy, come back
        self.state = msg
        if self.fault == "state_nan" and self.first <= self._step(msg.header.stamp) <= self.last:
            bad = copy.deepcopy(msg)
            n = len(bad.omega_r_pu)
            bad.omega_r_pu = [float("nan")] * n
            bad.p_e_pu = [float("inf")] * n
            bad.p_e_mean_pu = [float("nan")] * n
            bad.wind_speed_mps = [float("-inf")] * n
            self.pub.publish(bad)

    def on_model(self, msg: KoopmanModel):
        self.model = msg

    def _step(self, stamp) -> int:
        return round((stamp.sec * 1e9 + stamp.nanosec) / (self.values["dt_s"] * 1e9))

    def on_tick(self, msg: GridState):
        k = int(msg.step)
        if self.k is not None and k != self.k + 1:
            return  # not the grid's next step: our own garbage, come back
        self.k = k
        if k > self.last:
            self.done = True
            return
        if k < self.first:
            return
        g = self.values["group_id"]
        if self.fault in ("p_ref_jump", "p_ref_wrong_group") and self.state is not None:
            s = self.state
            cmd = PowerCommand()
            cmd.header.stamp = msg.header.stamp
            cmd.group_id = g if self.fault == "p_ref_jump" else g + 1
            level = s.p_min_pu if k % 2 == 0 else s.p_max_pu
            cmd.p_ref_pu = [float(level)] * len(s.omega_r_pu)
            cmd.source = f"fault:{self.fault}"
            self.pub.publish(cmd)
        elif self.fault == "frequency_garbage":
            bad = copy.deepcopy(msg)
            kind = (k - self.first) % 6
            if kind == 0:
                bad.frequency_hz = bad.delta_f_hz = float("nan")
            elif kind == 1:
                bad.delta_f_hz, bad.frequency_hz = 25.0, bad.f_ref_hz + 25.0
            elif kind == 2:
                bad.delta_f_hz = -bad.delta_f_hz - 0.5   # fields that disagree
            elif kind == 3:
                pass                                     # a duplicate
            else:
                j = k - 3 if kind == 4 else k + 5        # an old step, then one from the future
                bad.step = j
                bad.header.stamp = to_time_msg(round(j * self.values["dt_s"] * 1e9))
                bad.delta_f_hz = -0.9
                bad.frequency_hz = bad.f_ref_hz - 0.9
            self.pub.publish(bad)
            if kind != 3:  # for the campaign's scoring: which /grid/state samples were not the plant's
                self.get_logger().info(f"sent /grid/state step {bad.step} frequency_hz {float(bad.frequency_hz)!r} "
                                       f"delta_f_hz {float(bad.delta_f_hz)!r}")
        elif self.fault == "bad_model" and self.model is not None and k == self.first:
            bad = copy.deepcopy(self.model)
            bad.header.stamp = msg.header.stamp
            bad.a_matrix = (1.5 * np.asarray(self.model.a_matrix)).tolist()
            self.pub.publish(bad)


def main(argv=None):
    sys.exit(run_node(lambda a: FaultNode(), NODE_NAME, FAULT_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
