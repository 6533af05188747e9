"""The MPC policy end to end: models from the pre-run history, then the closed loop,
through the ROS graph (identification + MPC nodes beside the plant) or in one process.

In both paths the groups' local mode is droop, which is what a group falls back to if the
MPC's command does not arrive in time.
"""
from __future__ import annotations

from pathlib import Path

from sim_nodes.farm import FarmSim
from sim_nodes.scenario import Scenario
from wfc_ros.core import models
from wfc_ros.core.controller import CONTROLLER_PARAMS, FarmController, GroupState
from wfc_ros.core.params import validate
from wfc_ros.core.runlog import RunLog
from wfc_ros.tools.history import cached_history_models, save_models
from wfc_ros.ros.params_file import write_params_file
from wfc_ros.tools.scenarios import mpc_scenario


def online_method(fit_method: str) -> str:
    """The identification node's method that refits the models of this fitter online."""
    kind = models.fitter(fit_method).kind
    if not kind.ONLINE_METHOD:
        raise ValueError(f"fit method {fit_method!r}: the identification node has no online fit of "
                         f"{kind.__name__} models (run it in-process)")
    return kind.ONLINE_METHOD


def pre_run_models(sc: Scenario, graph: bool, history_s: float = 600.0, fit_method: str = "paper") -> dict:
    """The MPC's models from the pre-run history: through the graph one per group (the
    identification node models each group on its unit means), in-process one per unit."""
    return cached_history_models(sc, history_s, per_unit=not graph, method=fit_method)


def run_mpc_graph(sc: Scenario, out: Path, kdf_pu_per_hz: float, progress=None, mpc_overrides=None,
                  bag_dir: Path | None = None, history_s: float = 600.0, fit_method: str = "paper",
                  models: dict | None = None) -> RunLog:
    """models: pre_run_models(sc, graph=True, ...) when already fitted (they do not depend on
    K_df), else fitted here."""
    from wfc_ros.tools.graph import NODE_MODULES, collect_run, node_command

    sc = mpc_scenario(sc, kdf_pu_per_hz)
    out.mkdir(parents=True, exist_ok=True)
    if models is None:
        models = pre_run_models(sc, True, history_s, fit_method)
    paths = save_models(models, out / "models")
    gids = [g["group_id"] for g in sc.groups]
    shared = {"dt_s": sc.dt_s, "group_ids": gids}
    sections = {
        # the node refits each model online by its kind's method
        "identification": {**shared, "initial_model_files": [paths[g][0] for g in gids],
                           "method": online_method(fit_method)},
        "mpc": {**shared, "autostart": True, "policy": "mpc", "kdf_pu_per_hz": kdf_pu_per_hz,
                **(mpc_overrides or {})},
    }
    pf = out / "controller_params.yaml"
    write_params_file(pf, sections)
    extra = [("identification", node_command(NODE_MODULES["identification"], str(pf), "identification")),
             ("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))]
    return collect_run(sc, out, extra_nodes=extra, progress=progress, bag_dir=bag_dir)


class InProcessMpc:
    """The MPC node's engine (FarmController) as a FarmSim controller, without DDS: each step
    it is given every group's sample of step k and the grid's frequency, as the node is."""

    def __init__(self, sim: FarmSim, models: dict, kdf_pu_per_hz: float, values: dict | None = None):
        gids = [p.group_id for p in sim.plants]
        v = validate({**(values or {}), "dt_s": sim.dt, "group_ids": gids, "policy": "mpc",
                      "kdf_pu_per_hz": kdf_pu_per_hz}, CONTROLLER_PARAMS, "mpc")
        self.ctrl = FarmController(v)
        for g in gids:
            self.ctrl.add_model(g, models[g])
        self.results = []

    def __call__(self, k, t, f, sim):
        for p in sim.plants:
            g, d = sim.log.groups[p.group_id], p.dfig   # the group's sample at t_k
            self.ctrl.add_state(p.group_id, k, GroupState(
                g["omega_r_pu"][-1], g["wind_speed_mps"][-1], g["p_mppt_pu"][-1], g["p_ref_pu"][-1],
                p.unit_rating_mw, d.p_min_pu, d.p_max_pu, d.omega_min_pu, d.omega_max_pu,
                g["p_avail_pu"][-1], g["p_deload_pu"][-1]))
        self.ctrl.add_tick(k, sim.grid.delta_f_hz)
        (step,) = self.ctrl.take_steps()
        self.results.append(step.result)
        return step.p_ref_pu


def run_mpc_in_process(sc: Scenario, kdf_pu_per_hz: float, values: dict | None = None,
                       models: dict | None = None):
    sc = mpc_scenario(sc, kdf_pu_per_hz)
    if models is None:
        models = pre_run_models(sc, False)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, models, kdf_pu_per_hz, values)
    log = sim.run(sc.grid["duration_s"], ctrl)
    return log, ctrl.results
