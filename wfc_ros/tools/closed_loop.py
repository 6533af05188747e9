"""The MPC policy end to end: models from the pre-run history, then the closed loop,
through the ROS graph (identification + MPC nodes beside the plant) or in one process.

In both paths the groups' local mode is droop, which is what a group falls back to if the
MPC's command does not arrive in time.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from sim_nodes.farm import FarmSim
from wfc_ros.core.runlog import RunLog
from sim_nodes.scenario import Scenario
from wfc_ros.tools.history import history_models, save_models
from wfc_ros.core.mpc import MPC_PARAMS, FarmMpc
from wfc_ros.core.params import spec, validate
from wfc_ros.ros.params_file import write_params_file
from wfc_ros.tools.scenarios import mpc_scenario


def run_mpc_graph(sc: Scenario, out: Path, kdf_pu_per_hz: float, progress=None, mpc_overrides=None,
                  bag_dir: Path | None = None) -> RunLog:
    from wfc_ros.tools.graph import NODE_MODULES, collect_run, node_command

    sc = mpc_scenario(sc, kdf_pu_per_hz)
    out.mkdir(parents=True, exist_ok=True)
    models = history_models(sc, per_unit=False)  # the identification node models each group
    paths = save_models(models, out / "models")
    gids = [g["group_id"] for g in sc.groups]
    shared = {"dt_s": sc.dt_s, "group_ids": gids}
    sections = {
        "identification": {**shared, "initial_model_files": [paths[g][0] for g in gids]},
        "mpc": {**shared, "autostart": True, "policy": "mpc", "kdf_pu_per_hz": kdf_pu_per_hz,
                **(mpc_overrides or {})},
    }
    pf = out / "controller_params.yaml"
    write_params_file(pf, sections)
    extra = [("identification", node_command(NODE_MODULES["identification"], str(pf), "identification")),
             ("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))]
    return collect_run(sc, out, extra_nodes=extra, progress=progress, state_subscribers=2, grid_subscribers=1,
                       bag_dir=bag_dir)


class InProcessMpc:
    """The same FarmMpc core as the node, as a FarmSim controller (no DDS)."""

    def __init__(self, sim: FarmSim, models: dict, kdf_pu_per_hz: float, values: dict | None = None):
        self.sim = sim
        v = validate(values or {}, spec(MPC_PARAMS), "mpc")
        d = sim.plants[0].dfig
        w = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in sim.plants])
        self.mpc = FarmMpc(w, d.p_min_pu, d.p_max_pu, d.omega_min_pu, d.omega_max_pu,
                           d.p_rate_pu_per_s * sim.dt, v, sim.dt)
        i = 0
        for p in sim.plants:
            ms = models[p.group_id]
            if len(ms) == p.n_units:
                for j in range(p.n_units):
                    self.mpc.set_model(i + j, ms[j])
            else:
                self.mpc.set_model(range(i, i + p.n_units), ms[0])
            i += p.n_units
        self.mpc.prepare()
        self.kdf = kdf_pu_per_hz
        self.results = []

    def __call__(self, k, t, f, sim):
        g = sim.log.groups
        gids = [p.group_id for p in sim.plants]
        cat = lambda f_: np.concatenate([g[i][f_][-1] for i in gids])  # noqa: E731
        r = self.mpc.step(cat("omega_r_pu"), cat("wind_speed_mps"), cat("p_mppt_pu"), cat("p_ref_pu"),
                          sim.grid.delta_f_hz, self.kdf)
        self.results.append(r)
        out, i = {}, 0
        for p in sim.plants:
            out[p.group_id] = r.p_ref_pu[i:i + p.n_units]
            i += p.n_units
        return out


def run_mpc_in_process(sc: Scenario, kdf_pu_per_hz: float, values: dict | None = None):
    sc = mpc_scenario(sc, kdf_pu_per_hz)
    models = history_models(sc)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, models, kdf_pu_per_hz, values)
    log = sim.run(sc.grid["duration_s"], ctrl)
    return log, ctrl.results
