"""Identification node: a model of every turbine group (SDMD, or an ARX on delays), fitted online.

Subscribes /farm/group_<id>/state (rotor speed, applied P_ref, wind; the unit mean when a
group models every turbine) and publishes /farm/group_<id>/model (msg_schemas/KoopmanModel,
transient local) whenever GroupIdentifier accepts a new model, then /identification/progress
(msg_schemas/IdentificationProgress: how far it has got, for a lock-step MPC). /diagnostics at
1 Hz, one status per group (wfc_ros.core.diagnostics.identification_status): OK while collecting the
first window (the warm-up) and when a candidate no better than the model in use is kept
(counted); WARN when samples were refused or a candidate was unfit for control; ERROR without
a usable model after model_warmup_s of samples; STALE when the group's measurements stop. Run:
  ros2 run wfc_ros identification_node --ros-args --params-file ident.yaml
"""
from __future__ import annotations

import sys
import time

from rclpy.node import Node

from msg_schemas.msg import IdentificationProgress, KoopmanModel, TurbineGroupState
from wfc_ros.core import diagnostics as dg
from wfc_ros.core.identification import IDENT_NODE_PARAMS, FarmIdentifier
from wfc_ros.ros.convert import from_time_msg, model_msg, progress_msg
from wfc_ros.ros.node_util import (QOS_DATA, QOS_MODEL, QOS_PROGRESS, Diagnostics, counted, declare_params, offered,
                                   run_node)
from wfc_ros.core.params import ParamError
from wfc_ros.core.models import load_model

SAMPLE_TIMEOUT_S = 2.0  # wall time without a group's state before its input is reported STALE

NODE_NAME = "identification"

class IdentificationNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.values = v = declare_params(self, IDENT_NODE_PARAMS, lambda new: "restart to change identification parameters")
        self.farm = FarmIdentifier(v)
        self.idents = self.farm.idents
        # transient local: a late joiner gets the latest model from the writer's history, at its
        # next heartbeat (100 ms with config/fastdds.xml)
        self.pubs = {g: counted(self.create_publisher(KoopmanModel, f"/farm/group_{g}/model", QOS_MODEL))
                     for g in v["group_ids"]}
        self.progress_pub = counted(self.create_publisher(IdentificationProgress, "/identification/progress",
                                                          offered(QOS_PROGRESS)))
        self.last_progress = None
        for g in v["group_ids"]:
            self.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                     lambda msg, g=g: self.on_state(g, msg), QOS_DATA)
        self.last_wall = {g: None for g in v["group_ids"]}
        self.increase = {g: dg.Increase() for g in v["group_ids"]}
        Diagnostics(self, self.diagnostics, hardware_id="identification")
        files = [f for f in v["initial_model_files"] if f]
        if files and len(files) != len(v["group_ids"]):
            raise ParamError(f"node '{self.get_name()}': initial_model_files has {len(files)} entries, "
                             f"group_ids has {len(v['group_ids'])}")
        for g, f in zip(v["group_ids"], files):
            try:
                m = load_model(f)
            except ValueError as exc:
                raise ParamError(f"node '{self.get_name()}': initial_model_files: {exc}") from None
            ident = self.idents[g]
            self.farm.start_from(g, m)
            self.publish(g, model_msg(g, m, ident, 0))
            self.get_logger().info(f"group {g}: initial {m.method} model from {f} ({m.describe()})")

    def publish(self, gid: int, msg: KoopmanModel):
        self.pubs[gid].publish(msg)

    def on_state(self, gid: int, msg: TurbineGroupState):
        if msg.group_id != gid or not len(msg.omega_r_pu):
            return
        self.last_wall[gid] = time.monotonic()
        stamp_ns = from_time_msg(msg.header.stamp)
        upd = self.farm.add_state(gid, stamp_ns, msg.omega_r_pu, msg.p_ref_pu, msg.wind_speed_mps, msg.pitch_deg,
                                  msg.inertia_s, msg.omega_min_pu)
        if upd.model is not None:
            self.publish(gid, model_msg(gid, upd.model, self.idents[gid], stamp_ns))
        progress = self.farm.progress()
        if progress[0] is not None and progress != self.last_progress:   # after the model it covers
            self.progress_pub.publish(progress_msg(*progress))
            self.last_progress = progress
        if upd.log == "info":
            self.get_logger().info(f"group {gid}: {upd.reason}")
        elif upd.log == "warning":
            self.get_logger().warning(f"group {gid}: {upd.reason}")

    def diagnostics(self) -> list:
        out = []
        for g, ident in self.idents.items():
            c = ident.counts
            new = self.increase[g].take(rejected=c.rejected, unfit=c.models_unfit)
            values = {"samples_accepted": c.accepted, "samples_rejected": c.rejected, "gaps": c.gaps,
                      "exact_repeats_ignored": self.farm.repeats[g],
                      "models_published": c.models_published, "models_kept": c.models_kept,
                      "models_kept_within_tolerance": c.models_kept_close, "models_unfit": c.models_unfit,
                      "last_reason": self.farm.last_reason(g),
                      "recent_rmse_pu": f"{ident.model_score:.4f}" if ident.model is not None else "-",
                      "skill_vs_persistence": f"{ident.model_skill:.3f}" if ident.model_skill is not None else "-"}
            if ident.arx_rec is not None:   # the rows the ARX is fitted on ("all": no pitch, or too few)
                values["arx_pitch_regime"] = ident.arx_rec.regime or "all"
            age = None if self.last_wall[g] is None else time.monotonic() - self.last_wall[g]
            out.append((f"group_{g}", dg.identification_status(
                ident.model is not None, c.accepted, self.values["min_samples"], c.accepted * self.values["dt_s"],
                self.values["model_warmup_s"], new["rejected"], new["unfit"], self.farm.last_reason(g), age,
                SAMPLE_TIMEOUT_S, **values)))
        return out


def main(argv=None):
    sys.exit(run_node(lambda a: IdentificationNode(), NODE_NAME, IDENT_NODE_PARAMS, argv))


if __name__ == "__main__":
    main()
