"""The MPC policy end to end: models from the pre-run history, then the closed loop,
through the ROS graph (identification + MPC nodes beside the plant) or in one process.

In both paths the groups' local mode is droop, which is what a group falls back to if the
MPC's command does not arrive in time.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from sim_nodes.farm import FarmSim, RunLog
from sim_nodes.scenario import Scenario
from wfc_ros.history import history_models, save_models
from wfc_ros.mpc import MPC_PARAMS, FarmMpc
from wfc_ros.params import spec, validate, write_params_file


def mpc_scenario(sc: Scenario, kdf_pu_per_hz: float | None = None) -> Scenario:
    """Copy of the scenario with local droop as the fallback and lock-step commands."""
    sc = copy.deepcopy(sc)
    for g in sc.groups:
        g["control_mode"] = "droop"
        g["wait_for_command"] = True
        if kdf_pu_per_hz is not None:
            g["kdf_pu_per_hz"] = kdf_pu_per_hz
    return sc


def run_mpc_graph(sc: Scenario, out: Path, kdf_pu_per_hz: float, progress=None, mpc_overrides=None,
                  bag_dir: Path | None = None) -> RunLog:
    from wfc_ros.graph import NODE_MODULES, collect_run, node_command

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


def mpc_summary(status: list) -> dict:
    """Tracking, latency and fallback statistics of a run's MPC statuses (dicts or MpcResult)."""
    as_dicts = bool(status) and isinstance(status[0], dict)
    rows = []
    for s in status:
        if as_dicts:
            rows.append((s["droop_tracking_error_pu"], s["fallback"], s["fallback_reason"],
                         s["step_time_s"], s["solve_time_s"], s["saturated"]))
        else:
            rows.append((s.tracking_error_pu, bool(s.fallback), s.fallback, s.solve_s, s.solve_s, s.saturated))
    if not rows:
        return {"steps": 0}
    err = np.array([abs(r[0]) for r in rows if not r[1] and not r[5]])
    step = np.array([r[3] for r in rows])
    return {"steps": len(rows), "fallbacks": int(sum(r[1] for r in rows)),
            "fallback_reasons": sorted({r[2] for r in rows if r[1]}),
            "saturated_steps": int(sum(r[5] for r in rows)),
            "max_droop_tracking_error_pu": float(err.max()) if err.size else None,
            "step_time_median_s": float(np.median(step)), "step_time_p99_s": float(np.percentile(step, 99))}
