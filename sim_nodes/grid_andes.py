"""Grid frequency from ANDES (CURENT's power-system simulator): a standard test system, its
machines, governors and exciters, with the wind farm as a constant-power injection at a bus.

The case's loads are constant power in the time-domain simulation (so a load step is a
set-point change) and scaled by ``andes_load_scale``: the farm then supplies a large share of
the load while the synchronous units keep their dispatch, which keeps every governor off its
limits at initialisation (a farm that displaced them instead drove the IEEE 14-bus slack
machine below its TGOV1 VMIN). Each control step sets the farm's injection to the groups' mean
power of that step and advances the simulation by dt (lock-step, as the one-machine grid).
The frequency is the centre-of-inertia one, sum(M_i omega_i) / sum(M_i) over the synchronous
machines. Events: the scenario's load step (every load by ``load_step_pu`` at
``load_step_time_s``) and, optionally, a generator trip (an ANDES Toggle).

ANDES is an optional dependency (requirements-andes.txt); it is imported only here.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sim_nodes.grid import GRID_PARAMS, Grid, GridOutputs
from wfc_ros.core.params import Param

FARM_IDX = "wfc_farm"

ANDES_PARAMS = (
    Param("grid_model", "sfr", "", "sfr: the one-machine system frequency response model; andes: an ANDES case (sim_nodes.grid_andes)", "issue 17", choices=("sfr", "andes")),
    Param("andes_case", "ieee14/ieee14_full.xlsx", "", "ANDES case: a file, or a name in ANDES's own case library", "ANDES 2.0 cases"),
    Param("andes_farm_bus", 14, "", "bus the wind farm injects at (constant power, unity power factor)", "our choice (IEEE 14: the far end of the 13.8 kV system)", lo=1),
    Param("andes_load_scale", 1.5, "", "every load of the case times this (P and Q), the synchronous dispatch kept: the farm's share of generation", "our choice (IEEE 14 with the paper's farm: 34 %)", lo=0.1, hi=10.0),
    Param("andes_trip_generator", "", "", "synchronous generator (ANDES idx, e.g. GENROU_2) tripped at andes_trip_time_s; '' = none", "issue 17"),
    Param("andes_trip_time_s", 1.0, "s", "time of the generator trip", "issue 17", lo=0.0),
    Param("andes_tstep_s", 1.0 / 30.0, "s", "ANDES's integration step (implicit trapezoid)", "ANDES default", lo=1e-4, hi=0.1),
)


def _case_path(name: str) -> str:
    import andes
    return name if Path(name).is_file() else andes.get_case(name)


class AndesGrid(GridOutputs):
    """The grid node's grid (the interface of sim_nodes.grid.Grid) on an ANDES case."""

    def __init__(self, values: dict):
        self.v = {p.name: values.get(p.name, p.default) for p in (*GRID_PARAMS, *ANDES_PARAMS)}
        self.t = 0.0
        self.w = 0.0
        self.p_wind_mw = 0.0
        self.rocof_hz_per_s = 0.0
        self.initialised = False
        self.step_applied = False

    def initialise(self, p_wind0_mw: float, t0: float = 0.0):
        import andes
        v = self.v
        if p_wind0_mw <= 0.0:
            raise ValueError("the wind farm must produce power at t = 0 to size the grid")
        andes.config_logger(stream_level=40)
        ss = andes.load(_case_path(v["andes_case"]), setup=False, no_output=True, default_config=True)
        for k in ("p2p", "q2q"):      # constant-power loads in the simulation: a step is a set-point change
            setattr(ss.PQ.config, k, 1.0)
        for k in ("p2i", "p2z", "q2i", "q2z"):
            setattr(ss.PQ.config, k, 0.0)
        bus = int(v["andes_farm_bus"])
        if bus not in ss.Bus.idx.v:
            raise ValueError(f"andes_farm_bus {bus} is not a bus of {v['andes_case']} (buses {ss.Bus.idx.v})")
        self.sb_mva = float(ss.config.mva)
        ss.add("PQ", {"idx": FARM_IDX, "name": "wind farm", "bus": bus, "p0": -p_wind0_mw / self.sb_mva, "q0": 0.0,
                      "Vn": ss.Bus.Vn.v[ss.Bus.idx.v.index(bus)]})
        if v["andes_trip_generator"]:
            ss.add("Toggle", {"model": "SynGen", "dev": v["andes_trip_generator"], "t": float(v["andes_trip_time_s"])})
        if not ss.setup():
            raise RuntimeError(f"{v['andes_case']}: ANDES setup failed")
        self.loads = [i for i in ss.PQ.idx.v if i != FARM_IDX]
        uid = [ss.PQ.idx2uid(i) for i in self.loads]
        scale = float(v["andes_load_scale"])
        ss.PQ.set("p0", self.loads, np.asarray(ss.PQ.p0.v)[uid] * scale, attr="v")
        ss.PQ.set("q0", self.loads, np.asarray(ss.PQ.q0.v)[uid] * scale, attr="v")
        if not ss.PFlow.run():
            raise RuntimeError(f"{v['andes_case']}: the power flow with the farm at bus {bus} did not converge")
        ss.TDS.config.no_tqdm = True
        ss.TDS.config.tstep = float(v["andes_tstep_s"])
        ss.TDS.config.tf = t0
        ss.TDS.init()
        if ss.TDS.test_ok is not True:
            raise RuntimeError(f"{v['andes_case']}: ANDES's initialisation is not clean (clamped limits or "
                               "equation mismatches): change andes_load_scale or andes_farm_bus")
        self.ss = ss
        self.p_load_set0 = np.asarray(ss.PQ.Ppf.v)[uid].copy()
        self.m = np.asarray(ss.GENROU.M.v, float) * np.asarray(ss.GENROU.Sn.v, float) / self.sb_mva
        if abs(float(ss.config.freq) - v["f_ref_hz"]) > 1e-9:
            raise ValueError(f"f_ref_hz {v['f_ref_hz']:g} Hz, but {v['andes_case']} is a {ss.config.freq:g} Hz "
                             "system: set f_ref_hz to match")
        self.p_load0_mw = float(self.p_load_set0.sum()) * self.sb_mva
        self.s_hydro_mw = float(np.sum(ss.GENROU.Sn.v))   # the synchronous units' rating
        self.t = t0
        self.w = self._coi() - 1.0
        self.p_wind_mw = p_wind0_mw
        self.p_hydro_mw = self._p_sync_mw()
        self.initialised = True
        return self

    def _coi(self) -> float:
        """Centre-of-inertia speed [pu]; a tripped machine (u = 0) no longer counts."""
        g = self.ss.GENROU
        m = self.m * np.asarray(g.u.v, float)
        return float(m @ np.asarray(g.omega.v, float) / m.sum())

    def _p_sync_mw(self) -> float:
        g = self.ss.GENROU
        return float(np.asarray(g.Pe.v, float) @ np.asarray(g.u.v, float)) * self.sb_mva

    def p_load_mw(self, t: float, w: float) -> float:
        """The loads' set-point at t (constant power: no frequency dependence here)."""
        v = self.v
        step = v["load_step_pu"] if t >= v["load_step_time_s"] - 1e-9 else 0.0
        return self.p_load0_mw * (1.0 + step)

    def integrate(self, dt: float, p_wind_mw: float):
        """Advance ANDES by dt with the farm injecting p_wind_mw over the step."""
        v, ss = self.v, self.ss
        if not self.step_applied and self.t >= v["load_step_time_s"] - 1e-9:
            ss.PQ.set("Ppf", self.loads, self.p_load_set0 * (1.0 + v["load_step_pu"]), attr="v")
            self.step_applied = True
        ss.PQ.set("Ppf", FARM_IDX, -p_wind_mw / self.sb_mva, attr="v")
        w0 = self.w
        ss.TDS.config.tf = self.t + dt
        if not ss.TDS.run() and ss.TDS.converged is False:
            raise RuntimeError(f"ANDES did not converge in the step to t = {self.t + dt:.2f} s")
        self.t += dt
        self.w = self._coi() - 1.0
        self.rocof_hz_per_s = (self.w - w0) * v["f_ref_hz"] / dt
        self.p_wind_mw = p_wind_mw
        self.p_hydro_mw = self._p_sync_mw()
        return self


def make_grid(values: dict):
    """The grid of ``values['grid_model']``: sfr (sim_nodes.grid.Grid) or andes."""
    if values.get("grid_model", "sfr") == "andes":
        try:
            import andes  # noqa: F401
        except ImportError:
            raise ValueError("grid_model andes needs ANDES: pip install -r requirements-andes.txt") from None
        return AndesGrid(values)
    return Grid(values)
