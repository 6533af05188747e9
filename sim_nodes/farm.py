"""In-process co-simulation of the farm and grid, with the exact step sequence of the ROS
graph (grid node = lock-step master, one node per turbine group):

  step k, t_k = k dt:
    1. each group picks its orders from (central command for t_k | local mode, delta_f_k)
    2. each group integrates its units over [t_k, t_k+1] with the wind of step k held
    3. the grid integrates over the same interval with the groups' mean electrical power
    4. samples at t_k+1 are published / recorded: the state at t_k+1 and the hub wind measured
       then, which is the wind of step k+1 (less ``wind_measurement_lag_steps``)
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from sim_nodes.dfig import TurbineArray, aero_power_pu
from sim_nodes.grid_andes import make_grid
from sim_nodes.scenario import GroupPlant, Scenario
from wfc_ros.core.runlog import RunLog

ALL = slice(None)


def group_sample(arr: TurbineArray, sl: slice, v, pe_mean, p_ord, mode, v_measured=None) -> dict:
    """One group's measurements at the current instant (fields of TurbineGroupState): ``v`` the
    hub wind now, ``v_measured`` what the anemometer reports (default: v)."""
    v = np.asarray(v, float)
    v_meas = v if v_measured is None else np.asarray(v_measured, float)
    return {
        "omega_r_pu": arr.omega_r[sl].copy(), "omega_g_pu": arr.omega_g[sl].copy(),
        "wind_speed_mps": v_meas.copy(), "pitch_deg": arr.theta[sl].copy(),
        "p_mech_pu": aero_power_pu(arr.p, arr.omega_r[sl], v, arr.theta[sl]),
        "p_e_pu": arr.p_e[sl].copy(), "p_e_mean_pu": np.array(pe_mean, float),
        "p_mppt_pu": arr.p_mppt()[sl],
        "p_ref_pu": np.array(p_ord, float), "mode": np.array(mode, float),
        "p_avail_pu": arr.p_avail[sl].copy(), "p_deload_pu": arr.p_deload[sl].copy(),
    }


class GroupSim:
    """Turbine groups of one DFIG make, integrated together: the step that a group's node
    (one group) and the in-process farm (every group of that make) both take (steps 1, 2
    and 4 of the sequence above)."""

    def __init__(self, plants, dt_s: float):
        self.plants = [plants] if isinstance(plants, GroupPlant) else list(plants)
        if len({p.dfig for p in self.plants}) != 1:
            raise ValueError("the groups of one GroupSim must share their DFIG data")
        self.dt = dt_s
        self.slices, i = [], 0
        for p in self.plants:
            self.slices.append(slice(i, i + p.n_units))
            i += p.n_units
        self.arr = TurbineArray(self.plants[0].dfig, i)
        self.arr.set_step(dt_s)
        self.lags = [p.values.get("wind_measurement_lag_steps", 0) for p in self.plants]
        self.p_order = None   # the orders applied in the last step (the envelope's rate base)

    def _wind(self, k: int) -> np.ndarray:
        """The hub wind of step k."""
        return np.concatenate([p.wind.at_step(k) for p in self.plants])

    def _winds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(the hub wind at t_k, what the anemometers report then: the wind of step k - lag)."""
        v = self._wind(k)
        if not any(self.lags):
            return v, v
        return v, np.concatenate([p.wind.at_step(k - lag) for p, lag in zip(self.plants, self.lags)])

    def initialise(self, k: int) -> list[dict]:
        """Every unit at its MPPT equilibrium for the wind of step k; one sample per group."""
        v, vm = self._winds(k)
        self.arr.init_steady_state(v)
        pe, zero = self.arr.p_e, np.zeros(self.arr.n)
        self.p_order = pe.copy()
        return [group_sample(self.arr, sl, v[sl], pe[sl], pe[sl], zero[sl], vm[sl]) for sl in self.slices]

    def step(self, k: int, delta_f_hz: float) -> list[dict]:
        """Step k: each group's orders from its central command for t_k (or its local mode),
        the units integrated over [t_k, t_k+1] with the wind of step k held; one sample at
        t_k+1 per group."""
        a = self.arr
        omega, p_mppt, p_e = a.omega_r, a.p_mppt(), a.p_e
        last = self.p_order
        orders = [p.control.orders(k * self.dt, delta_f_hz, omega[sl], p_mppt[sl], p_e[sl],
                                   None if last is None else last[sl], a.p_avail[sl])
                  for p, sl in zip(self.plants, self.slices)]
        mode, p_cmd, dp = (np.concatenate([o[j] for o in orders]) for j in range(3))
        band = None   # only an order that follows the MPPT order moves within the step
        if last is not None and a.p.central_order == "follow_mppt":
            bands = [p.control.rate_band(last[sl]) for p, sl in zip(self.plants, self.slices)]
            band = (np.concatenate([b[0] for b in bands]), np.concatenate([b[1] for b in bands]))
        pe_mean, p_ord = self.arr.integrate(self._wind(k), mode, p_cmd, dp, band)
        self.p_order = np.array(p_ord, float)
        v, vm = self._winds(k + 1)   # the sample is at t_k+1
        return [group_sample(self.arr, sl, v[sl], pe_mean[sl], p_ord[sl], mode[sl], vm[sl]) for sl in self.slices]


def run_context(scenario: Scenario) -> dict:
    """What a run's metrics are measured against: the event's time (the load step, or an ANDES
    generator or line trip, whichever comes first), the droop K_df."""
    g = scenario.grid
    events = [g["load_step_time_s"]] if g["load_step_pu"] else []
    if g.get("grid_model", "sfr") != "sfr":
        if g.get("andes_trip_generator"):
            events.append(g["andes_trip_time_s"])
        if g.get("andes_trip_line"):
            events.append(g["andes_line_trip_time_s"])
    return {"event_time_s": min(events) if events else None,
            "kdf_pu_per_hz": scenario.groups[0]["kdf_pu_per_hz"]}


Controller = Callable[[int, float, float, dict], dict | None]


class FarmSim:
    """All groups of a scenario and the grid in one process."""

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.dt = scenario.dt_s
        self.plants = [GroupPlant.build(g) for g in scenario.groups]
        makes: dict = {}  # groups of one DFIG make are integrated together
        for i, p in enumerate(self.plants):
            makes.setdefault(p.dfig, []).append(i)
        self.makes = [(idx, GroupSim([self.plants[i] for i in idx], self.dt)) for idx in makes.values()]
        self.n = sum(p.n_units for p in self.plants)
        self.rating = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in self.plants])
        self.k = 0
        samples = self._by_group(lambda sim: sim.initialise(0))
        p_e0 = np.concatenate([s["p_e_pu"] for s in samples])
        self.grid = make_grid(scenario.grid).initialise(float(p_e0 @ self.rating))
        self.log = RunLog(self.dt, **run_context(scenario))
        for p in self.plants:
            self.log.unit_rating_mw[p.group_id] = p.unit_rating_mw
            self.log.turbines_per_unit[p.group_id] = p.turbines_per_unit
            self.log.omega_min_pu[p.group_id] = p.dfig.omega_min_pu
        self._record(samples)

    def _by_group(self, call) -> list[dict]:
        """call(GroupSim) for every make, its samples put back in the scenario's group order."""
        out = [None] * len(self.plants)
        for idx, sim in self.makes:
            for i, sample in zip(idx, call(sim)):
                out[i] = sample
        return out

    def _record(self, samples):
        self.log.add_grid(self.k * self.dt, self.grid.frequency_hz, self.grid.p_wind_mw)
        for p, sample in zip(self.plants, samples):
            self.log.add_group(p.group_id, sample)

    def step(self, commands: dict | None = None):
        """One control step. ``commands``: {group_id: p_ref array} stamped t_k."""
        t = self.k * self.dt
        df = self.grid.delta_f_hz
        for p in self.plants:
            if commands and p.group_id in commands:
                p.control.accept_command(t, commands[p.group_id])
        samples = self._by_group(lambda sim: sim.step(self.k, df))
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
