"""The scenario is a ROS 2 params file: one section per node (``grid``,
``turbine_group_<id>``) and shared values under ``/**``. This module holds the node
parameter schemas and builds the plant pieces from validated values, for the nodes and for
the in-process simulation alike.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from sim_nodes.dfig import DFIG_PARAMS, DfigParams, make_values
from sim_nodes.grid import GRID_PARAMS
from sim_nodes.grid_andes import ANDES_PARAMS
from sim_nodes.local_control import LOCAL_MODES, LocalControl
from sim_nodes.wind import WIND_PARAMS, WindField, unit_means_mps
from wfc_ros.core.params import DT_S, ROS_BUILTIN, Param, ParamError, group_ids_param, spec, validate

SIM_PARAMS = (
    DT_S,
    Param("seed", 1, "", "seed of every random draw (wind); same seed, same run", "", lo=0),
)

GRID_NODE_PARAMS = spec(SIM_PARAMS, GRID_PARAMS, ANDES_PARAMS, (
    group_ids_param("turbine groups the grid waits for each step"),
    Param("duration_s", 10.0, "s", "simulated time to run; 0 runs until stopped", "paper IV.B (10 s)", lo=0.0),
    Param("real_time", False, "", "pace steps by the wall clock instead of as fast as possible", ""),
    Param("step_timeout_s", 2.0, "s", "wall time to wait for a group's state before holding its last power", "our choice", lo=0.01),
    Param("startup_timeout_s", 60.0, "s", "wall time to wait for every group before giving up", "our choice", lo=0.1),
    Param("min_subscribers", 0, "", "start only when this many subscribers see /grid/state", "", lo=0),
    Param("startup_settle_s", 0.3, "s", "wall time between seeing min_subscribers and the first sample (DDS matching is not symmetric: a reader counted here may not yet receive)", "our choice; a recorder lost step 0 without it", lo=0.0, hi=10.0),
    Param("end_wait_max_s", 10.0, "s", "after the last step, wall time the grid stays up at most until every reliable reader has acknowledged every sample it published and min_subscribers read /grid/state (a restarted recorder is sent the run's end; a dead reader counts until its 5 s DDS lease ends)", "our choice; config/fastdds.xml leaseDuration", lo=0.5, hi=120.0),
))

GROUP_NODE_PARAMS = spec(SIM_PARAMS, (
    Param("group_id", 1, "", "index of this group (topics /farm/group_<id>/...)", "", lo=1, hi=999),
    Param("n_turbines", 50, "", "DFIGs in the group", "paper IV.A (50 x 1.5 MW)", lo=1, hi=1000),
    Param("turbine_rating_mw", 1.5, "MW", "rating of one DFIG", "paper IV.A", lo=0.01),
    Param("per_turbine", False, "", "model every DFIG (true) or the group as one aggregated unit", ""),
    Param("control_mode", "mppt", "", "local mode used without a fresh central command: mppt, droop, or an adaptive droop of the literature (droop_underspeed: ramped out below underspeed_withdraw_pu; droop_variable: the gain times the available power; droop_ke: the gain proportional to the kinetic energy above omega_min)", "paper IV.B; refs. [9], [10] of the paper; GE WindINERTIA (docs/plant.md)", choices=tuple(LOCAL_MODES)),
    Param("underspeed_withdraw_pu", 0.75, "pu", "droop_underspeed: the rotor speed below which the response is ramped out, to none at omega_min", "GE WindINERTIA's under-speed protection; value our choice (omega_min + 0.05)", lo=0.3, hi=1.3),
    Param("ke_gain_omega_ref_pu", 1.0, "pu", "droop_ke: the rotor speed at which the gain equals kdf_pu_per_hz (it scales with omega^2 - omega_min^2)", "paper ref. [10]; value our choice (synchronous speed)", lo=0.3, hi=1.5),
    Param("kdf_pu_per_hz", 0.2, "pu/Hz", "local droop gain K_df, per unit of each unit's rating", "paper IV.B", lo=0.0, hi=5.0),
    Param("fsm_deadband_hz", 0.0, "Hz", "droop deadband: no response while the frequency deviation is within it", "RfG art. 15(2)(d): adjustable 0-0.5 Hz; paper case 0", lo=0.0, hi=0.5),
    Param("fsm_insensitivity_hz", 0.0, "Hz", "droop insensitivity: the response moves only when delta_f has moved by more than this", "RfG art. 15(2)(d): at most 0.01 Hz; paper case 0", lo=0.0, hi=0.01),
    Param("lfsm_o", False, "", "in MPPT mode, answer over-frequency (LFSM-O): dP = -lfsm_o_kdf (delta_f - threshold) above the threshold", "RfG art. 13(2)"),
    Param("lfsm_o_threshold_hz", 0.2, "Hz", "LFSM-O threshold above nominal", "RfG art. 13(2): 50.2-50.5 Hz", lo=0.2, hi=0.5),
    Param("lfsm_o_kdf_pu_per_hz", 0.4, "pu/Hz", "LFSM-O gain per unit of rating; 0.4 pu/Hz is a 5 % droop at 50 Hz", "RfG art. 13(2): droop 2-12 %", lo=1.0 / 6.0, hi=1.0),
    Param("command_timeout_s", 0.35, "s", "a central P_ref older than this (sim time) is stale: local mode", "our choice (3 steps)", lo=0.0),
    Param("wait_for_command", False, "", "in lock-step, wait for the central P_ref of each step", ""),
    Param("command_wait_s", 1.0, "s", "wall time to wait for that command before using the local mode", "our choice", lo=0.0),
    Param("min_subscribers", 1, "", "announce readiness once this many subscribers see the state topic", "", lo=0),
), WIND_PARAMS, DFIG_PARAMS)


def group_node_name(group_id: int) -> str:
    return f"turbine_group_{group_id}"


@dataclass
class GroupPlant:
    """The pieces of one turbine group that both its node and the in-process farm use."""
    values: dict
    dfig: DfigParams
    control: LocalControl
    wind: WindField
    n_units: int
    turbines_per_unit: int
    unit_rating_mw: float

    @property
    def group_id(self) -> int:
        return self.values["group_id"]

    @classmethod
    def build(cls, values: dict, explicit=None) -> "GroupPlant":
        """The plant of validated group ``values``. The make's own values (make_values) replace
        the DFIG parameters not in ``explicit``; None (a node's parameters): those still at
        their default."""
        if explicit is None:
            explicit = {k for k, prm in GROUP_NODE_PARAMS.items() if values.get(k) != prm.default}
        try:
            values = make_values(values, explicit)
        except ValueError as exc:
            raise ParamError(f"group {values.get('group_id')}: {exc}") from None
        dfig = DfigParams.from_params(values)
        per = values["per_turbine"]
        n_units = values["n_turbines"] if per else 1
        tpu = 1 if per else values["n_turbines"]
        control = LocalControl(n_units=n_units, local_mode=values["control_mode"],
                               kdf_pu_per_hz=values["kdf_pu_per_hz"], p_min_pu=dfig.p_min_pu,
                               p_max_pu=dfig.p_max_pu, command_timeout_s=values["command_timeout_s"],
                               p_rate_pu_per_s=dfig.p_rate_pu_per_s, omega_min_pu=dfig.omega_min_pu,
                               dt_s=values["dt_s"],
                               **{k: values[k] for k in ("underspeed_withdraw_pu", "ke_gain_omega_ref_pu", "fsm_deadband_hz", "fsm_insensitivity_hz", "lfsm_o",
                                                         "lfsm_o_threshold_hz", "lfsm_o_kdf_pu_per_hz")})
        try:
            wind = WindField(values, values["dt_s"], values["seed"], values["group_id"], n_units)
        except ValueError as exc:
            raise ParamError(f"group {values['group_id']}: {exc}") from None
        return cls(values, dfig, control, wind, n_units, tpu, values["turbine_rating_mw"] * tpu)


CONTROL_SECTIONS = ("identification", "mpc")   # a scenario file may set them: read by wfc_ros.tools


@dataclass
class Scenario:
    path: str
    grid: dict
    groups: list  # validated value dicts, one per group id
    nodes: dict = field(default_factory=dict)   # the controller nodes' sections as given (CONTROL_SECTIONS)

    @property
    def dt_s(self) -> float:
        return self.grid["dt_s"]


def scenario_from_sections(sections: dict, where: str = "<scenario>") -> Scenario:
    shared = sections.get("**", {})
    known = set(GRID_NODE_PARAMS) | set(GROUP_NODE_PARAMS) | set(ROS_BUILTIN)
    for name in shared:
        if name not in known:
            raise ParamError(f"{where}: /**: unknown parameter '{name}'")
    grid_vals = {**{k: v for k, v in shared.items() if k in GRID_NODE_PARAMS}, **sections.get("grid", {})}
    grid = validate(grid_vals, GRID_NODE_PARAMS, f"{where}: grid", allow_unknown=ROS_BUILTIN)
    groups = []
    for gid in grid["group_ids"]:
        name = group_node_name(gid)
        vals = {**{k: v for k, v in shared.items() if k in GROUP_NODE_PARAMS}, **sections.get(name, {})}
        vals.setdefault("group_id", gid)
        g = validate(vals, GROUP_NODE_PARAMS, f"{where}: {name}", allow_unknown=ROS_BUILTIN)
        try:  # the make's own values for what this scenario does not set
            g = make_values(g, set(vals))
        except ValueError as exc:
            raise ParamError(f"{where}: {name}: {exc}") from None
        try:
            unit_means_mps(g, g["n_turbines"])
        except ValueError as exc:
            raise ParamError(f"{where}: {name}: {exc}") from None
        if g["group_id"] != gid:
            raise ParamError(f"{where}: {name}: parameter 'group_id' is {g['group_id']}, expected {gid}")
        if g["dt_s"] != grid["dt_s"] or g["seed"] != grid["seed"]:
            raise ParamError(f"{where}: {name}: dt_s and seed must equal the grid's (set them under /**)")
        groups.append(g)
    # sections of other nodes (identification, MPC, recorder) are validated by those nodes
    return Scenario(where, grid, groups, {n: dict(sections[n]) for n in CONTROL_SECTIONS if sections.get(n)})


def scenario_sections(sc: Scenario) -> dict:
    """Validated scenario back to params-file sections (every value explicit)."""
    out = {"grid": dict(sc.grid)}
    for g in sc.groups:
        out[group_node_name(g["group_id"])] = dict(g)
    return out
