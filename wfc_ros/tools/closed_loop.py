"""The MPC policy end to end, through the ROS graph (identification + MPC nodes beside the
plant) or in one process, on either model source:

- ``pre-run``: models fitted on the plant's pre-run history (wfc_ros.tools.history), given to
  the identification node as its initial models; it refines them online;
- ``online``: no history; the identifier starts from nothing and the MPC takes each group's
  models as they arrive (a group without one gets its local droop share meanwhile).

Both paths run the same engines: FarmIdentifier (the identification node's) on every group's
state, FarmController (the MPC node's) on the states, the frequency and the identifier's
models, from the same parameter sections (controller_sections). In both paths the groups'
local mode is droop, which is what a group falls back to if the MPC's command does not arrive
in time.
"""
from __future__ import annotations

import time
from pathlib import Path

from sim_nodes.farm import FarmSim
from sim_nodes.scenario import Scenario
from wfc_ros.core import models as model_kinds
from wfc_ros.core.controller import CONTROLLER_PARAMS, MPC_NODE_PARAMS, FarmController, GroupState, step_status
from wfc_ros.core.identification import IDENT_NODE_PARAMS, FarmIdentifier
from wfc_ros.core.params import validate
from wfc_ros.core.runlog import RunLog
from wfc_ros.tools.history import cached_history_models, save_models
from wfc_ros.ros.params_file import write_params_file
from wfc_ros.tools.scenarios import mpc_scenario, waits_for_identification

MODEL_SOURCES = ("pre-run", "online")


def online_method(fit_method: str) -> str:
    """The identification node's method that refits the models of this fitter online."""
    kind = model_kinds.fitter(fit_method).kind
    if not kind.ONLINE_METHOD:
        raise ValueError(f"fit method {fit_method!r}: the identification node has no online fit of "
                         f"{kind.__name__} models (run it in-process)")
    return kind.ONLINE_METHOD


def pre_run_models(sc: Scenario, graph: bool, history_s: float = 600.0, fit_method: str = "paper") -> dict:
    """The MPC's models from the pre-run history: through the graph one per group (the
    identification node models each group on its unit means), in-process one per unit."""
    return cached_history_models(sc, history_s, per_unit=not graph, method=fit_method)


def controller_sections(sc: Scenario, kdf_pu_per_hz: float, model_source: str = "pre-run",
                        fit_method: str = "paper", model_files: dict | None = None, mpc: dict | None = None,
                        identification: dict | None = None) -> dict:
    """The identification and MPC nodes' parameters for a run: the scenario file's sections of
    them, then the run's. Pre-run: the identification node starts from ``model_files`` and
    refits by their kind's online method. Online: no model files, the identification's method
    as the scenario sets it (or its default), and the MPC joins the grid's tick at once
    (model_wait_s 0: no model is on its way)."""
    if model_source not in MODEL_SOURCES:
        raise ValueError(f"model source {model_source!r}; known: {', '.join(MODEL_SOURCES)}")
    gids = [g["group_id"] for g in sc.groups]
    shared = {"dt_s": sc.dt_s, "group_ids": gids}
    ident = {**sc.nodes.get("identification", {}), **shared}
    ctrl = {**sc.nodes.get("mpc", {}), **shared, "autostart": True, "policy": "mpc", "kdf_pu_per_hz": kdf_pu_per_hz}
    if model_source == "pre-run":
        ident["method"] = online_method(fit_method)
        if model_files:
            ident["initial_model_files"] = [model_files[g][0] for g in gids]
    else:
        ctrl["model_wait_s"] = 0.0
    ctrl.setdefault("wait_for_identification", waits_for_identification(sc))
    ident.update(identification or {})
    ctrl.update(mpc or {})
    return {"identification": ident, "mpc": ctrl}


def run_mpc_graph(sc: Scenario, out: Path, kdf_pu_per_hz: float, progress=None, mpc_overrides=None,
                  bag_dir: Path | None = None, history_s: float = 600.0, fit_method: str = "paper",
                  models: dict | None = None, model_source: str = "pre-run",
                  ident_overrides: dict | None = None) -> RunLog:
    """models: pre_run_models(sc, graph=True, ...) when already fitted (they do not depend on
    K_df), else fitted here (model_source pre-run)."""
    from wfc_ros.tools.graph import NODE_MODULES, collect_run, node_command

    sc = mpc_scenario(sc, kdf_pu_per_hz)
    out.mkdir(parents=True, exist_ok=True)
    paths = None
    if model_source == "pre-run":
        if models is None:
            models = pre_run_models(sc, True, history_s, fit_method)
        paths = save_models(models, out / "models")
    sections = controller_sections(sc, kdf_pu_per_hz, model_source, fit_method, paths, mpc_overrides,
                                   ident_overrides)
    pf = out / "controller_params.yaml"
    write_params_file(pf, sections)
    extra = [("identification", node_command(NODE_MODULES["identification"], str(pf), "identification")),
             ("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))]
    return collect_run(sc, out, extra_nodes=extra, progress=progress, bag_dir=bag_dir)


class InProcessMpc:
    """The identification and MPC nodes' engines (FarmIdentifier, FarmController) as a FarmSim
    controller, without DDS: each step every group's sample of step k goes to the identifier
    and the controller, the identifier's new models to the controller, and the grid's
    frequency to the controller, as the nodes receive them. ``models``: a group's pre-run
    model (the identifier starts from it, as from an initial model file) or one per unit (the
    identifier starts from nothing: its first model replaces them); a group not in it has no
    model until the identifier publishes one. ``values``: the controller's, its policy the MPC's
    unless they say otherwise. ``status``: /mpc/status of every step, as dicts."""

    def __init__(self, sim: FarmSim, models: dict | None, kdf_pu_per_hz: float, values: dict | None = None,
                 ident_values: dict | None = None):
        gids = [p.group_id for p in sim.plants]
        shared = {"dt_s": sim.dt, "group_ids": gids}
        v = validate({"policy": "mpc", **(values or {}), **shared, "kdf_pu_per_hz": kdf_pu_per_hz},
                     CONTROLLER_PARAMS, "mpc")
        iv = validate({**(ident_values or {}), **shared}, IDENT_NODE_PARAMS, "identification")
        self.ctrl = FarmController(v)
        self.ident = FarmIdentifier(iv)
        self.dt_ns = int(round(sim.dt * 1e9))
        for g, m in (models or {}).items():
            ms = list(m) if isinstance(m, (list, tuple)) else [m]
            if len(ms) == 1:   # the identification node publishes it at stamp 0
                self.ident.start_from(g, ms[0])
                self.ctrl.model_arrived(g, 0)
            self.ctrl.add_model(g, ms)
        self.results = []        # MpcResult of every step
        self.status = []         # its /mpc/status fields

    def accepted_responses(self) -> list:
        """[group, stamp_s, 10 s response] of every model the controller took (pu/pu)."""
        return [[g, t, r] for g, t, rs in self.ctrl.accepted for r in rs]

    def __call__(self, k, t, f, sim):
        stamp_ns = k * self.dt_ns
        for p in sim.plants:
            g, d = sim.log.groups[p.group_id], p.dfig   # the group's sample at t_k
            h = d.h_turbine_s + d.h_generator_s
            upd = self.ident.add_state(p.group_id, stamp_ns, g["omega_r_pu"][-1], g["p_ref_pu"][-1],
                                       g["wind_speed_mps"][-1], g["pitch_deg"][-1], h, d.omega_min_pu)
            if upd.model is not None:
                self.ctrl.model_arrived(p.group_id, stamp_ns)
                self.ctrl.add_model(p.group_id, upd.model, stamp_ns * 1e-9)
            self.ctrl.add_state(p.group_id, k, GroupState(
                g["omega_r_pu"][-1], g["wind_speed_mps"][-1], g["p_mppt_pu"][-1], g["p_ref_pu"][-1],
                p.unit_rating_mw, d.p_min_pu, d.p_max_pu, d.omega_min_pu, d.omega_max_pu,
                g["p_avail_pu"][-1], g["p_deload_pu"][-1], inertia_s=h))
        self.ctrl.add_ident_progress(*self.ident.progress())
        self.ctrl.add_tick(k, sim.grid.delta_f_hz)
        (step,) = self.ctrl.take_steps()
        self.results.append(step.result)
        self.status.append(step_status(step, time.perf_counter() - step.t0))
        return step.p_ref_pu


def in_process_values(sections: dict) -> tuple[dict, dict]:
    """(controller values, identifier values) of controller_sections' nodes: each section
    checked against its node's parameters, as the node would, then what the engines take."""
    ctrl = validate(sections["mpc"], MPC_NODE_PARAMS, "mpc")
    ident = validate(sections["identification"], IDENT_NODE_PARAMS, "identification")
    return ({k: x for k, x in ctrl.items() if k in CONTROLLER_PARAMS},
            {k: x for k, x in ident.items() if k != "initial_model_files"})


def run_mpc_in_process(sc: Scenario, kdf_pu_per_hz: float, values: dict | None = None,
                       models: dict | None = None, model_source: str = "pre-run",
                       ident_values: dict | None = None, fit_method: str = "paper"):
    """(RunLog, /mpc/status dicts, InProcessMpc) of the MPC in one process, from the same
    sections as the graph's (controller_sections)."""
    sc = mpc_scenario(sc, kdf_pu_per_hz)
    if model_source == "pre-run" and models is None:
        models = pre_run_models(sc, False, fit_method=fit_method)
    sections = controller_sections(sc, kdf_pu_per_hz, model_source, fit_method, None, values, ident_values)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, models if model_source == "pre-run" else None, kdf_pu_per_hz,
                        *in_process_values(sections))
    log = sim.run(sc.grid["duration_s"], ctrl)
    return log, ctrl.status, ctrl
