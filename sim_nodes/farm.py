"""In-process co-simulation of the farm and grid, with the exact step sequence of the ROS
graph (grid node = lock-step master, one node per turbine group):

  step k, t_k = k dt:
    1. each group picks its orders from (central command for t_k | local mode, delta_f_k)
    2. each group integrates its units over [t_k, t_k+1] with the wind of step k held
    3. the grid integrates over the same interval with the groups' mean electrical power
    4. samples at t_k+1 are published / recorded
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from sim_nodes.dfig import TurbineArray, aero_power_pu, p_mppt_pu
from sim_nodes.grid import Grid
from sim_nodes.scenario import GroupPlant, Scenario
from wfc_ros.core.runlog import RunLog

ALL = slice(None)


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


class GroupSim:
    """One turbine group's plant: its units' state, and the step that its node and the
    in-process farm both take (steps 1, 2 and 4 of the sequence above)."""

    def __init__(self, plant: GroupPlant, dt_s: float):
        self.plant = plant
        self.dt = dt_s
        self.arr = TurbineArray(plant.dfig, plant.n_units)
        self.arr.set_step(dt_s)
        self.sample: dict | None = None

    def initialise(self, k: int) -> dict:
        """Every unit at its MPPT equilibrium for the wind of step k."""
        v = self.plant.wind.at_step(k)
        self.arr.init_steady_state(v)
        self.sample = group_sample(self.arr, ALL, v, self.arr.p_e, self.arr.p_e, np.zeros(self.plant.n_units))
        return self.sample

    def step(self, k: int, delta_f_hz: float) -> dict:
        """Step k: orders from the central command for t_k (or the local mode), the units
        integrated over [t_k, t_k+1] with the wind of step k held; the sample at t_k+1."""
        mode, p_cmd, dp = self.plant.control.orders(k * self.dt, delta_f_hz)
        v = self.plant.wind.at_step(k)
        pe_mean, p_ord = self.arr.integrate(v, mode, p_cmd, dp)
        self.sample = group_sample(self.arr, ALL, v, pe_mean, p_ord, mode)
        return self.sample


Controller = Callable[[int, float, float, dict], dict | None]


class FarmSim:
    """All groups of a scenario and the grid in one process."""

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.dt = scenario.dt_s
        self.plants = [GroupPlant.build(g) for g in scenario.groups]
        self.groups = [GroupSim(p, self.dt) for p in self.plants]
        self.n = sum(p.n_units for p in self.plants)
        self.rating = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in self.plants])
        self.k = 0
        samples = [g.initialise(0) for g in self.groups]
        p_e0 = np.concatenate([g.arr.p_e for g in self.groups])
        self.grid = Grid(scenario.grid).initialise(float(p_e0 @ self.rating))
        self.log = RunLog(self.dt)
        for p in self.plants:
            self.log.unit_rating_mw[p.group_id] = p.unit_rating_mw
            self.log.turbines_per_unit[p.group_id] = p.turbines_per_unit
        self._record(samples)

    def _record(self, samples):
        self.log.add_grid(self.k * self.dt, self.grid.frequency_hz, self.grid.p_wind_mw)
        for p, sample in zip(self.plants, samples):
            self.log.add_group(p.group_id, sample)

    def step(self, commands: dict | None = None):
        """One control step. ``commands``: {group_id: p_ref array} stamped t_k."""
        t = self.k * self.dt
        df = self.grid.delta_f_hz
        samples = []
        for p, g in zip(self.plants, self.groups):
            if commands and p.group_id in commands:
                p.control.accept_command(t, commands[p.group_id])
            samples.append(g.step(self.k, df))
        pe_mean = np.concatenate([s["p_e_mean_pu"] for s in samples])
        self.grid.integrate(self.dt, float(pe_mean @ self.rating))
        self.k += 1
        self._record(samples)

    def run(self, duration_s: float, controller: Controller | None = None) -> RunLog:
        n = int(round(duration_s / self.dt))
        for _ in range(n):
            cmds = controller(self.k, self.k * self.dt, self.grid.frequency_hz, self) if controller else None
            self.step(cmds)
        return self.log
