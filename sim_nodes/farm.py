"""In-process co-simulation of the farm and grid, with the exact step sequence of the ROS
graph (grid node = lock-step master, one node per turbine group):

  step k, t_k = k dt:
    1. each group picks its orders from (central command for t_k | local mode, delta_f_k)
    2. each group integrates its units over [t_k, t_k+1] with the wind of step k held
    3. the grid integrates over the same interval with the groups' mean electrical power
    4. samples at t_k+1 are published / recorded
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from sim_nodes.dfig import TurbineArray, aero_power_pu, p_mppt_pu
from sim_nodes.grid import Grid
from sim_nodes.scenario import GroupPlant, Scenario
from wfc_ros.core.runlog import RunLog

def group_sample(arr: TurbineArray, sl: slice, v, pe_mean, p_ord, mode) -> dict:
    """One group's measurements at the current instant (fields of TurbineGroupState)."""
    v = np.asarray(v, float)
    return {
        "omega_r_pu": arr.omega_r[sl].copy(), "omega_g_pu": arr.omega_g[sl].copy(),
        "wind_speed_mps": v.copy(), "pitch_deg": arr.theta[sl].copy(),
        "p_mech_pu": aero_power_pu(arr.p, arr.omega_r[sl], v, arr.theta[sl]),
        "p_e_pu": arr.p_e[sl].copy(), "p_e_mean_pu": np.array(pe_mean, float),
        "p_mppt_pu": p_mppt_pu(arr.omega_r[sl], arr.p.omega_rated_pu),
        "p_ref_pu": np.array(p_ord, float), "mode": np.array(mode, float),
    }


Controller = Callable[[int, float, float, dict], dict | None]


class FarmSim:
    """All groups of a scenario in one process; groups with equal DFIG data share one array."""

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.dt = scenario.dt_s
        self.plants = [GroupPlant.build(g) for g in scenario.groups]
        dfigs = {p.dfig for p in self.plants}
        if len(dfigs) != 1:
            raise ValueError("groups with different DFIG data are not supported in-process yet")
        self.n = sum(p.n_units for p in self.plants)
        self.arr = TurbineArray(self.plants[0].dfig, self.n)
        self.arr.set_step(self.dt)
        self.slices, i = [], 0
        for p in self.plants:
            self.slices.append(slice(i, i + p.n_units))
            i += p.n_units
        self.rating = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in self.plants])
        self.k = 0
        self.arr.init_steady_state(self._wind(0))
        self.grid = Grid(scenario.grid).initialise(float(self.arr.p_e @ self.rating))
        self.log = RunLog(self.dt)
        for p in self.plants:
            self.log.unit_rating_mw[p.group_id] = p.unit_rating_mw
            self.log.turbines_per_unit[p.group_id] = p.turbines_per_unit
        self._record(self._wind(0), self.arr.p_e, self.arr.p_e, np.zeros(self.n))

    def _wind(self, k: int) -> np.ndarray:
        return np.concatenate([p.wind.at_step(k) for p in self.plants])

    def _record(self, v, pe_mean, p_ord, mode):
        self.log.add_grid(self.k * self.dt, self.grid.frequency_hz, self.grid.p_wind_mw)
        for p, sl in zip(self.plants, self.slices):
            self.log.add_group(p.group_id, group_sample(self.arr, sl, v[sl], pe_mean[sl], p_ord[sl], mode[sl]))

    def step(self, commands: dict | None = None):
        """One control step. ``commands``: {group_id: p_ref array} stamped t_k."""
        t = self.k * self.dt
        df = self.grid.delta_f_hz
        modes, cmds, dps = [], [], []
        for p in self.plants:
            if commands and p.group_id in commands:
                p.control.accept_command(t, commands[p.group_id])
            m, c, d = p.control.orders(t, df)
            modes.append(m)
            cmds.append(c)
            dps.append(d)
        mode = np.concatenate(modes)
        v = self._wind(self.k)
        pe_mean, p_ord = self.arr.integrate(v, mode, np.concatenate(cmds), np.concatenate(dps))
        self.grid.integrate(self.dt, float(pe_mean @ self.rating))
        self.k += 1
        self._record(v, pe_mean, p_ord, mode)

    def run(self, duration_s: float, controller: Controller | None = None) -> RunLog:
        n = int(round(duration_s / self.dt))
        for _ in range(n):
            cmds = controller(self.k, self.k * self.dt, self.grid.frequency_hz, self) if controller else None
            self.step(cmds)
        return self.log
