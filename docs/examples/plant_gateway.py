"""A plant gateway that is not ROS: it stands in for the whole plant on plain DDS (Eclipse
Cyclone DDS's Python binding, `pip install cyclonedds`), speaking wfc_ros's topics by their
ROS 2 DDS names as msg_schemas/README.md ("A gateway for the whole plant") states them.

Each control step k (dt 0.1 s):
  1. publish every group's TurbineGroupState of step k on rt/farm/group_<id>/state
     (stamp t_k = k dt; p_ref_pu: the order the unit applied over [t_k-1, t_k]),
  2. then the GridState of step k on rt/grid/state (stamp t_k, step k),
  3. wait (up to --command-wait-s of wall time) for each group's PowerCommand stamped t_k on
     rt/farm/group_<id>/p_ref; a group without one runs its local droop over the step,
  4. apply the orders over [t_k, t_k+1] and advance.

The plant here is example_plant.ExamplePlant (a 2.0 MW make and a reheat steam grid written
apart from wfc_ros). An integrator replaces it with the farm's SCADA reads and writes: the
`sample()` and `step(orders)` of the same shape. /mpc/status and the groups' models are read
too (optional), for the run's record.

    python plant_gateway.py --domain 0 --out run.json --warmup 60 --duration 30 --seed 1 [--local]

--local: no controller; the plant runs local droop and waits for nothing (the baseline).
"""

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

# A graph started with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST discovers over unicast on
# 127.0.0.1 only: a gateway on the same host must do the same.
LOCALHOST_ONLY = ("<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
                  "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
                  "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>"
                  "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>")
if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST":
    os.environ.setdefault("CYCLONEDDS_URI", LOCALHOST_ONLY)

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint16, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from example_plant import INERTIA_S, OMEGA_MAX_PU, OMEGA_MIN_PU, P_MAX_PU, P_MIN_PU, ExamplePlant  # noqa: E402


def matched(writer) -> int:
    """How many readers a writer has matched. The binding counts, then lists: a reader that
    matches between the two raises IndexError (seen with cyclonedds 11.0.1), so that try counts as none."""
    try:
        return len(writer.get_matched_subscriptions())
    except IndexError:
        return 0


# -- the exchanged types, field by field as in msg_schemas/msg/*.msg (order and types matter) --
@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
class TurbineGroupState_(IdlStruct, typename="msg_schemas::msg::dds_::TurbineGroupState_"):
    header: Header_
    group_id: uint16
    rated_power_mw: float64
    turbines_per_unit: uint16
    p_min_pu: float64
    p_max_pu: float64
    omega_min_pu: float64
    omega_max_pu: float64
    omega_r_pu: sequence[float64]
    omega_g_pu: sequence[float64]
    wind_speed_mps: sequence[float64]
    pitch_deg: sequence[float64]
    p_mech_pu: sequence[float64]
    p_e_pu: sequence[float64]
    p_e_mean_pu: sequence[float64]
    p_mppt_pu: sequence[float64]
    p_ref_pu: sequence[float64]
    mode: sequence[uint8]
    p_avail_pu: sequence[float64]
    p_deload_pu: sequence[float64]
    commands_rejected: uint32
    commands_clamped: uint32
    commands_stale: uint32
    inertia_s: float64


@dataclass
class GridState_(IdlStruct, typename="msg_schemas::msg::dds_::GridState_"):
    header: Header_
    frequency_hz: float64
    f_ref_hz: float64
    delta_f_hz: float64
    rocof_hz_per_s: float64
    p_load_mw: float64
    p_hydro_mw: float64
    p_wind_mw: float64
    step: uint32
    groups_missing: sequence[uint16]


@dataclass
class PowerCommand_(IdlStruct, typename="msg_schemas::msg::dds_::PowerCommand_"):
    header: Header_
    group_id: uint16
    p_ref_pu: sequence[float64]
    source: str


@dataclass
class MpcStatus_(IdlStruct, typename="msg_schemas::msg::dds_::MpcStatus_"):
    header: Header_
    step: uint32
    policy: str
    kdf_pu_per_hz: float64
    delta_f_hz: float64
    solver_status: str
    iterations: uint32
    solve_time_s: float64
    step_time_s: float64
    objective: float64
    droop_tracking_error_pu: float64
    fallback: bool
    fallback_reason: str
    saturated: bool
    units: uint32
    cost_omega: float64
    cost_move: float64
    cost_dev: float64
    cost_slack: float64
    groups_on_droop_share: sequence[uint16]
    models_accepted: uint32
    models_rejected: uint32
    last_model_rejection: str


@dataclass
class KoopmanModel_(IdlStruct, typename="msg_schemas::msg::dds_::KoopmanModel_"):
    header: Header_
    group_id: uint16
    observables: str
    observable_exprs: sequence[str]
    alpha: float64
    n_lift: uint16
    n_input: uint16
    a_matrix: sequence[float64]
    b_matrix: sequence[float64]
    dt_s: float64
    residual_rms_pu: float64
    recent_rmse_pu: float64
    window_samples: uint32
    condition: float64
    spectral_radius: float64
    samples_rejected: uint32
    gaps: uint32
    method: str
    delays: uint16


def stamp(t_ns: int) -> Header_:
    return Header_(Time_(t_ns // 10**9, t_ns % 10**9), "")


def t_ns_of(h: Header_) -> int:
    return h.stamp.sec * 10**9 + h.stamp.nanosec


class Gateway:
    """The plant's DDS side: writers of the states and the grid, readers of the commands (and,
    for the record, of /mpc/status and the models)."""

    def __init__(self, domain: int, group_ids, record: bool = True):
        self.dp = DomainParticipant(domain)
        reliable = Policy.Reliability.Reliable(duration(seconds=1))
        # as wfc_ros's publishers: reliable, keep-last 1000, transient local for a late reader
        data = Qos(reliable, Policy.History.KeepLast(1000), Policy.Durability.TransientLocal)
        self.gids = list(group_ids)
        self.states = {g: DataWriter(self.dp, Topic(self.dp, f"rt/farm/group_{g}/state", TurbineGroupState_), qos=data)
                       for g in self.gids}
        self.grid = DataWriter(self.dp, Topic(self.dp, "rt/grid/state", GridState_), qos=data)
        # the MPC's commands: reliable, keep-last 1 (only the newest P_ref matters)
        self.commands = {g: DataReader(self.dp, Topic(self.dp, f"rt/farm/group_{g}/p_ref", PowerCommand_),
                                       qos=Qos(reliable, Policy.History.KeepLast(1))) for g in self.gids}
        self.status = self.models = None
        if record:
            self.status = DataReader(self.dp, Topic(self.dp, "rt/mpc/status", MpcStatus_),
                                     qos=Qos(reliable, Policy.History.KeepLast(100000)))
            # models: reliable, transient local (the latest on joining), every one kept
            self.models = {g: DataReader(self.dp, Topic(self.dp, f"rt/farm/group_{g}/model", KoopmanModel_),
                                         qos=Qos(reliable, Policy.History.KeepLast(10000), Policy.Durability.TransientLocal))
                           for g in self.gids}

    def wait_for_readers(self, grid_readers: int, state_readers: int, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if (matched(self.grid) >= grid_readers
                    and all(matched(w) >= state_readers for w in self.states.values())):
                return True
            time.sleep(0.05)
        return False

    def publish(self, k: int, t_ns: int, s: dict, rating_mw: float, turbines_per_unit: int):
        for g in self.gids:
            x = s["groups"][g]
            self.states[g].write(TurbineGroupState_(
                stamp(t_ns), g, rating_mw, turbines_per_unit, P_MIN_PU, P_MAX_PU, OMEGA_MIN_PU, OMEGA_MAX_PU,
                *(list(map(float, x[f])) for f in ("omega_r_pu", "omega_g_pu", "wind_speed_mps", "pitch_deg",
                                                   "p_mech_pu", "p_e_pu", "p_e_mean_pu", "p_mppt_pu", "p_ref_pu")),
                [int(m) for m in x["mode"]], list(map(float, x["p_avail_pu"])), list(map(float, x["p_deload_pu"])),
                0, 0, 0, INERTIA_S))
        self.grid.write(GridState_(stamp(t_ns), s["frequency_hz"], 50.0, s["delta_f_hz"], s.get("rocof_hz_per_s", 0.0),
                                   s["p_load_mw"], s["p_steam_mw"], s["p_wind_mw"], k, []))

    def commands_for(self, t_ns: int, wait_s: float) -> dict:
        """{group: (P_ref, source)} of the commands stamped t_ns that came within wait_s."""
        got, end = {}, time.monotonic() + wait_s
        while len(got) < len(self.gids) and time.monotonic() < end:
            for g, r in self.commands.items():
                if g in got:
                    continue
                for c in r.take(N=10):
                    if t_ns_of(c.header) == t_ns and len(c.p_ref_pu) == 1:
                        got[g] = (float(c.p_ref_pu[0]), c.source)
            if len(got) < len(self.gids):
                time.sleep(0.0005)
        return got

    def drain(self) -> tuple[list, list]:
        status, models = [], []
        if self.status is not None:
            status = [{"step": int(s.step), "fallback": bool(s.fallback), "fallback_reason": s.fallback_reason,
                       "groups_on_droop_share": list(s.groups_on_droop_share), "models_accepted": int(s.models_accepted),
                       "models_rejected": int(s.models_rejected), "last_model_rejection": s.last_model_rejection}
                      for s in self.status.take(N=100000)]
            for g, r in self.models.items():
                models += [{"group_id": g, "t_s": t_ns_of(m.header) * 1e-9, "method": m.method, "delays": int(m.delays),
                            "n_lift": int(m.n_lift), "n_input": int(m.n_input), "a_matrix": list(m.a_matrix),
                            "b_matrix": list(m.b_matrix), "observables": m.observables, "alpha": float(m.alpha),
                            "observable_exprs": list(m.observable_exprs), "dt_s": float(m.dt_s)}
                           for m in r.take(N=10000)]
        return status, models


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    ap.add_argument("--out", required=True, help="the run's record (JSON)")
    ap.add_argument("--seed", type=int, default=1, help="wind seed (1)")
    ap.add_argument("--warmup", type=float, default=60.0, help="simulated seconds before the load step (60)")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds after it (30)")
    ap.add_argument("--kdf", type=float, default=0.2, help="local droop K_df [pu/Hz] (0.2)")
    ap.add_argument("--local", action="store_true", help="no controller: local droop, no waiting")
    ap.add_argument("--command-wait-s", type=float, default=1.0, help="wall time to wait for a P_ref (1.0)")
    ap.add_argument("--grid-readers", type=int, default=1, help="readers of rt/grid/state to wait for (1: the MPC)")
    ap.add_argument("--state-readers", type=int, default=2, help="readers of each state topic (2: identification, MPC)")
    ap.add_argument("--settle-s", type=float, default=2.0,
                    help="wall time between seeing the readers and the first sample (2.0)")
    ap.add_argument("--period-s", type=float, default=0.0,
                    help="wall time of a step at least (0: as fast as the controller answers; a real gateway: 0.1)")
    ap.add_argument("--probe-every-s", type=float, default=10.0, help="the plant's own 10 s responses, this often")
    a = ap.parse_args(argv)

    dt = 0.1
    plant = ExamplePlant(seed=a.seed, dt_s=dt, kdf_pu_per_hz=a.kdf, event_time_s=a.warmup + 0.5)
    gw = Gateway(a.domain, plant.group_ids, record=not a.local)
    if not a.local and not gw.wait_for_readers(a.grid_readers, a.state_readers, 120.0):
        print("plant_gateway: the controller's readers did not appear within 120 s", file=sys.stderr)
        return 1
    time.sleep(a.settle_s)   # DDS matching is not symmetric: a matched reader may not yet receive
    k_end = int(round((a.warmup + a.duration) / dt))
    probe_every = max(int(round(a.probe_every_s / dt)), 1)
    rec = {"dt_s": dt, "seed": a.seed, "event_time_s": plant.event_time_s, "local": a.local, "samples": [],
           "commands": {}, "timeouts": [], "plant_response_10s": [], "latency_s": []}
    last_f = None
    for k in range(k_end + 1):
        s = plant.sample()
        s["rocof_hz_per_s"] = 0.0 if last_f is None else (s["frequency_hz"] - last_f) / dt
        last_f = s["frequency_hz"]
        t_ns = k * int(round(dt * 1e9))
        t0 = time.monotonic()
        gw.publish(k, t_ns, s, plant.rating_mw, plant.TURBINES_PER_GROUP)
        rec["samples"].append(s)
        if k % probe_every == 0:
            rec["plant_response_10s"].append([s["t_s"], plant.response_10s()])
        if k == k_end:
            break
        got = {} if a.local else gw.commands_for(t_ns, a.command_wait_s)
        if not a.local:
            rec["latency_s"].append(time.monotonic() - t0)
            missing = [g for g in plant.group_ids if g not in got]
            if missing:
                rec["timeouts"].append([k, missing])
            rec["commands"][k] = {g: list(v) for g, v in got.items()}
        plant.step({g: v[0] for g, v in got.items()})
        rest = a.period_s - (time.monotonic() - t0)
        if rest > 0:
            time.sleep(rest)
    time.sleep(0.5)
    rec["mpc_status"], rec["models"] = gw.drain()
    Path(a.out).write_text(json.dumps(rec, default=float) + "\n")
    print(f"plant_gateway: {k_end} steps, {len(rec['timeouts'])} without a P_ref from every group", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
