"""Messages <-> core objects: every msg_schemas conversion the nodes and tools use, in one place."""
from __future__ import annotations

import numpy as np

from msg_schemas.msg import IdentificationProgress, KoopmanModel, MpcStatus, PowerCommand, TurbineGroupState
from wfc_ros.core import models
from wfc_ros.core.controller import STATUS_FIELDS, GroupState, Step, step_status
from wfc_ros.core.runlog import GROUP_FIELDS, RunLog


def to_time_msg(ns: int):
    from builtin_interfaces.msg import Time
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time_msg(t) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


def step_of(stamp, dt_s: float) -> int:
    """The control step a stamp t_k = k dt belongs to."""
    return round(from_time_msg(stamp) / (dt_s * 1e9))


# -- the identifier's progress ------------------------------------------------------------
def progress_msg(stamp_ns: int, newest_model_ns: dict) -> IdentificationProgress:
    """IdentificationProgress of FarmIdentifier.progress()."""
    msg = IdentificationProgress()
    msg.header.stamp = to_time_msg(int(stamp_ns))
    msg.header.frame_id = "identification"
    msg.group_ids = [int(g) for g in newest_model_ns]
    msg.newest_model_stamp_ns = [int(n) for n in newest_model_ns.values()]
    return msg


def progress_from_msg(msg: IdentificationProgress) -> tuple:
    """(stamp_ns, {group: newest model stamp [ns]}) for FarmController.add_ident_progress."""
    return from_time_msg(msg.header.stamp), dict(zip((int(g) for g in msg.group_ids),
                                                     (int(n) for n in msg.newest_model_stamp_ns)))


# -- models ------------------------------------------------------------------------------
def model_msg(gid: int, m, ident, stamp_ns: int) -> KoopmanModel:
    """A KoopmanModel from a model (any kind of wfc_ros.core.models) and its identifier
    (wfc_ros.core.identification)."""
    msg = KoopmanModel()
    msg.header.stamp = to_time_msg(stamp_ns)
    msg.group_id = gid
    h = m.header()
    msg.observables = h["observables"]
    msg.observable_exprs = list(h["observable_exprs"])
    msg.delays = int(h["delays"])
    msg.alpha = float(h["alpha"])
    msg.n_lift, msg.n_input = m.B.shape
    msg.a_matrix = m.A.ravel().tolist()
    msg.b_matrix = m.B.ravel().tolist()
    msg.dt_s = m.dt_s
    msg.residual_rms_pu = float(m.residual_rms)
    msg.recent_rmse_pu = float(ident.model_score)
    msg.window_samples = int(m.n_samples)
    msg.condition = float(m.condition)
    msg.spectral_radius = models.spectral_radius(m)
    c = ident.counts
    msg.samples_rejected = c.rejected
    msg.gaps = c.gaps
    msg.method = m.method
    return msg


def model_from_msg(msg: KoopmanModel):
    """The model a KoopmanModel message carries, of the kind its ``method`` makes
    (ValueError if inconsistent)."""
    n, m = msg.n_lift, msg.n_input
    if len(msg.a_matrix) != n * n or len(msg.b_matrix) != n * m:
        raise ValueError(f"group {msg.group_id}: A/B sizes {len(msg.a_matrix)}/{len(msg.b_matrix)} "
                         f"do not match n_lift {n}, n_input {m}")
    kind = models.kind_of_method(msg.method)
    header = {"observables": msg.observables, "observable_exprs": list(msg.observable_exprs),
              "alpha": msg.alpha, "delays": msg.delays}
    return kind.from_state_space(np.reshape(msg.a_matrix, (n, n)), np.reshape(msg.b_matrix, (n, m)), header,
                                 msg.dt_s, f"group {msg.group_id} model", residual_rms=msg.residual_rms_pu,
                                 n_samples=msg.window_samples, condition=msg.condition,
                                 method=msg.method or "paper")


# -- group states ------------------------------------------------------------------------
def state_msg(plant, sample: dict, stamp_ns: int) -> TurbineGroupState:
    """A group's TurbineGroupState from one sample (sim_nodes.farm.group_sample fields) of
    its plant (sim_nodes.scenario.GroupPlant)."""
    c, d = plant.control.counters, plant.dfig
    m = TurbineGroupState()
    m.header.stamp = to_time_msg(stamp_ns)
    m.group_id = plant.group_id
    m.rated_power_mw = plant.unit_rating_mw
    m.turbines_per_unit = plant.turbines_per_unit
    m.p_min_pu, m.p_max_pu = d.p_min_pu, d.p_max_pu
    m.omega_min_pu, m.omega_max_pu = d.omega_min_pu, d.omega_max_pu
    m.inertia_s = d.h_turbine_s + d.h_generator_s
    for f in GROUP_FIELDS:
        if f != "mode":
            setattr(m, f, np.asarray(sample[f], float).tolist())
    m.mode = [int(x) for x in sample["mode"]]
    m.commands_rejected, m.commands_clamped, m.commands_stale = c.rejected, c.clamped, c.stale
    return m


def group_fields(msg) -> dict:
    """Every GROUP_FIELDS array of a TurbineGroupState; a field that a bag recorded before it
    existed comes back as NaN, one per unit."""
    n = len(msg.omega_r_pu)
    out = {}
    for f in GROUP_FIELDS:
        x = getattr(msg, f, None)
        out[f] = np.full(n, np.nan) if x is None or len(x) != n else np.asarray(x, float)
    return out


def group_state(msg: TurbineGroupState) -> GroupState:
    """What the farm controller reads of a TurbineGroupState."""
    extra = [np.asarray(x, float) if x is not None and len(x) == len(msg.omega_r_pu) else None
             for x in (getattr(msg, "p_avail_pu", None), getattr(msg, "p_deload_pu", None))]
    return GroupState(*(np.asarray(getattr(msg, f), float)
                        for f in ("omega_r_pu", "wind_speed_mps", "p_mppt_pu", "p_ref_pu")),
                      msg.rated_power_mw, msg.p_min_pu, msg.p_max_pu, msg.omega_min_pu, msg.omega_max_pu,
                      *extra, inertia_s=float(getattr(msg, "inertia_s", 0.0)))


# -- controller outputs ------------------------------------------------------------------
def command_msg(gid: int, p_ref_pu, stamp, source: str) -> PowerCommand:
    cmd = PowerCommand()
    cmd.header.stamp = stamp
    cmd.group_id = gid
    cmd.p_ref_pu = np.asarray(p_ref_pu, float).tolist()
    cmd.source = source
    return cmd


def command_source(step: Step) -> str:
    return f"mpc:{step.policy}" + (":fallback" if step.result.fallback else "")


def status_msg(step: Step, stamp, step_time_s: float) -> MpcStatus:
    st = MpcStatus()
    st.header.stamp = stamp
    for f, x in step_status(step, step_time_s).items():
        setattr(st, f, x)
    return st


def status_dict(m: MpcStatus) -> dict:
    """An /mpc/status message's fields (a field recorded before it existed: its default)."""
    return {f: (list(x) if isinstance(x, (list, tuple)) or hasattr(x, "tolist") else x)
            for f in STATUS_FIELDS if (x := getattr(m, f, None)) is not None}


def log_from_messages(dt_s: float, grid_msgs: dict, group_msgs: dict, k_end: int) -> RunLog:
    """The RunLog of steps 0..k_end from GridState (by step) and TurbineGroupState (by group,
    step) messages; RuntimeError naming the first lost steps."""
    log = RunLog(dt_s)
    missing = [k for k in range(k_end + 1) if k not in grid_msgs]
    if missing:
        raise RuntimeError(f"lost grid samples at steps {missing[:10]}")
    for k in range(k_end + 1):
        m = grid_msgs[k]
        log.add_grid(k * dt_s, m.frequency_hz, m.p_wind_mw)
    for gid, msgs in group_msgs.items():
        lost = [k for k in range(k_end + 1) if k not in msgs]
        if lost:
            raise RuntimeError(f"lost group {gid} samples at steps {lost[:10]}")
        first = msgs[0]
        log.unit_rating_mw[gid] = first.rated_power_mw
        log.turbines_per_unit[gid] = first.turbines_per_unit
        log.omega_min_pu[gid] = first.omega_min_pu
        for k in range(k_end + 1):
            m = msgs[k]
            log.add_group(gid, group_fields(m))
    return log
