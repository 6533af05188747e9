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
``load_step_time_s``), optionally a line trip (``andes_trip_line``) and a generator trip: for
the latter, ANDES Toggles open every line and transformer at the machine's bus, as ANDES's own
Kundur generator-trip case does (toggling the machine itself makes ANDES's solver stop shortly
after, with either exciter of these cases); from then on the machine is left out of the centre
of inertia and of the synchronous power.
``andes_load_model`` constant_power makes a load step a set-point change; after a generator
trip ANDES converges only with constant-impedance loads (the case files' own model). The case file's own
events (its Toggle, Fault and Alter devices, e.g. the line trip of ANDES's Kundur case) are
switched off, so that the scenario's are the only ones.

ANDES is an optional dependency (requirements-andes.txt); it is imported only here.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from sim_nodes.grid import GRID_PARAMS, Grid, GridOutputs
from wfc_ros.core.params import Param

FARM_IDX = "wfc_farm"

ANDES_PARAMS = (
    Param("grid_model", "sfr", "", "sfr: the one-machine system frequency response model; andes: an ANDES case (sim_nodes.grid_andes); andes_sfr: the one-machine equivalent of the ANDES case (sfr_equivalent), for the cross-check", "issue 17", choices=("sfr", "andes", "andes_sfr")),
    Param("andes_case", "ieee14/ieee14_full.xlsx", "", "ANDES case: a file, or a name in ANDES's own case library", "ANDES 2.0 cases"),
    Param("andes_farm_bus", 14, "", "bus the wind farm injects at (constant power, unity power factor)", "our choice (IEEE 14: the far end of the 13.8 kV system)", lo=1),
    Param("andes_load_scale", 1.5, "", "every load of the case times this (P and Q), the synchronous dispatch kept: the farm's share of generation", "our choice (IEEE 14 with the paper's farm: 34 %)", lo=0.1, hi=10.0),
    Param("andes_dispatch", "case", "", "case: the case's dispatch (the slack takes the rest); displaced: the farm displaces synchronous generation, every PV machine's dispatch scaled by (load - farm) / the case's generation", "our choice (Kundur: displaced, the farm a third of the generation)", choices=("case", "displaced")),
    Param("andes_trip_generator", "", "", "synchronous generator (its GENROU idx, e.g. GENROU_2, or 4 in Kundur's case) disconnected at andes_trip_time_s; '' = none", "issue 17"),
    Param("andes_trip_time_s", 1.0, "s", "time of the generator trip", "issue 17", lo=0.0),
    Param("andes_trip_line", "", "", "line or transformer (its ANDES Line idx, e.g. Line_8) opened at andes_line_trip_time_s; '' = none", "issue 17"),
    Param("andes_line_trip_time_s", 2.0, "s", "time of the line trip", "issue 17", lo=0.0),
    Param("andes_load_model", "constant_power", "", "the loads in the simulation: constant_power (a load step is a set-point change) or constant_impedance (ANDES's default; a generator trip converges only with it)", "ANDES 2.0 PQ model", choices=("constant_power", "constant_impedance")),
    Param("andes_tstep_s", 1.0 / 30.0, "s", "ANDES's integration step (implicit trapezoid)", "ANDES default", lo=1e-4, hi=0.1),
)


def _case_path(name: str) -> str:
    import andes
    return name if Path(name).is_file() else andes.get_case(name)


def _generator(ss, name: str, case: str):
    """The case's GENROU idx written as ``name`` (idx may be numbers in a case file)."""
    for idx in ss.GENROU.idx.v:
        if str(idx) == str(name):
            return idx
    raise ValueError(f"andes_trip_generator {name!r} is not a GENROU of {case} (machines {ss.GENROU.idx.v})")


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
        # no log file: with no log_path ANDES makes a new /tmp/andes-* directory per call
        andes.config_logger(stream_level=40, file=False, log_path=tempfile.gettempdir())
        ss = andes.load(_case_path(v["andes_case"]), setup=False, no_output=True, default_config=True)
        if v["andes_load_model"] == "constant_power":   # a load step is then a set-point change
            for k in ("p2p", "q2q"):
                setattr(ss.PQ.config, k, 1.0)
            for k in ("p2i", "p2z", "q2i", "q2z"):
                setattr(ss.PQ.config, k, 0.0)
        case_events = {m: list(getattr(ss, m).idx.v) for m in ("Toggle", "Fault", "Alter")
                       if hasattr(ss, m) and getattr(ss, m).n}
        bus = int(v["andes_farm_bus"])
        if bus not in ss.Bus.idx.v:
            raise ValueError(f"andes_farm_bus {bus} is not a bus of {v['andes_case']} (buses {ss.Bus.idx.v})")
        self.sb_mva = float(ss.config.mva)
        ss.add("PQ", {"idx": FARM_IDX, "name": "wind farm", "bus": bus, "p0": -p_wind0_mw / self.sb_mva, "q0": 0.0,
                      "Vn": ss.Bus.Vn.v[ss.Bus.idx.v.index(bus)]})
        self.trip_idx = _generator(ss, v["andes_trip_generator"], v["andes_case"]) if v["andes_trip_generator"] else None
        if v["andes_trip_line"]:
            line = next((i for i in ss.Line.idx.v if str(i) == str(v["andes_trip_line"])), None)
            if line is None:
                raise ValueError(f"andes_trip_line {v['andes_trip_line']!r} is not a line of {v['andes_case']} "
                                 f"(lines {ss.Line.idx.v})")
            ss.add("Toggle", {"model": "Line", "dev": line, "t": float(v["andes_line_trip_time_s"])})
        self.trip_lines = []
        if self.trip_idx is not None:
            gbus = ss.GENROU.bus.v[ss.GENROU.idx.v.index(self.trip_idx)]
            if gbus in ss.PQ.bus.v:
                raise ValueError(f"andes_trip_generator {v['andes_trip_generator']}: bus {gbus} also has a load, "
                                 "which opening its lines would drop too: choose a machine alone on its bus")
            self.trip_lines = [i for i, a, b in zip(ss.Line.idx.v, ss.Line.bus1.v, ss.Line.bus2.v) if gbus in (a, b)]
            for line in self.trip_lines:
                ss.add("Toggle", {"model": "Line", "dev": line, "t": float(v["andes_trip_time_s"])})
        if not ss.setup():
            raise RuntimeError(f"{v['andes_case']}: ANDES setup failed")
        for m, idxs in case_events.items():
            mdl = getattr(ss, m)
            for i in idxs:
                mdl.u.v[mdl.idx2uid(i)] = 0.0
        self.case_events_off = case_events
        self.loads = [i for i in ss.PQ.idx.v if i != FARM_IDX]
        uid = [ss.PQ.idx2uid(i) for i in self.loads]
        scale = float(v["andes_load_scale"])
        ss.PQ.set("p0", self.loads, np.asarray(ss.PQ.p0.v)[uid] * scale, attr="v")
        ss.PQ.set("q0", self.loads, np.asarray(ss.PQ.q0.v)[uid] * scale, attr="v")
        if v["andes_dispatch"] == "displaced":
            load = float(np.asarray(ss.PQ.p0.v)[uid].sum())
            gen = float(np.sum(ss.PV.p0.v)) + float(np.sum(ss.Slack.p0.v))
            self.dispatch_scale = (load - p_wind0_mw / self.sb_mva) / gen
            ss.PV.set("p0", ss.PV.idx.v, np.asarray(ss.PV.p0.v) * self.dispatch_scale, attr="v")
        if not ss.PFlow.run():
            raise RuntimeError(f"{v['andes_case']}: the power flow with the farm at bus {bus} did not converge")
        ss.TDS.config.no_tqdm = True
        ss.TDS.config.tstep = float(v["andes_tstep_s"])
        ss.TDS.config.max_iter = 50   # Newton iterations per step (ANDES: 15): a trip's discontinuity may need more
        ss.TDS.config.tf = t0
        ss.TDS.init()
        if ss.TDS.test_ok is not True:
            raise RuntimeError(f"{v['andes_case']}: ANDES's initialisation is not clean (clamped limits or "
                               "equation mismatches): change andes_load_scale, andes_dispatch or andes_farm_bus")
        self.ss = ss
        self.p_load_set0 = np.asarray(ss.PQ.Ppf.v)[uid].copy()
        self.m = np.asarray(ss.GENROU.M.v, float) * np.asarray(ss.GENROU.Sn.v, float) / self.sb_mva
        self.in_service = np.ones(ss.GENROU.n)      # 0 for a machine once it is tripped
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
        """Centre-of-inertia speed [pu]; a tripped machine no longer counts."""
        g = self.ss.GENROU
        m = self.m * np.asarray(g.u.v, float) * self.in_service
        return float(m @ np.asarray(g.omega.v, float) / m.sum())

    def _p_sync_mw(self) -> float:
        g = self.ss.GENROU
        return float(np.asarray(g.Pe.v, float) @ (np.asarray(g.u.v, float) * self.in_service)) * self.sb_mva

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
        ss.TDS.run()
        if abs(float(ss.dae.t) - (self.t + dt)) > 1e-6:     # ANDES stopped short: divergence or its stability criteria
            hint = (" (a generator trip converges only with andes_load_model constant_impedance)"
                    if self.trip_idx is not None and v["andes_load_model"] == "constant_power" else "")
            raise RuntimeError(f"ANDES did not converge in the step to t = {self.t + dt:.2f} s: it stopped at "
                               f"{float(ss.dae.t):.3f} s{hint}")
        self.t += dt
        if self.trip_idx is not None and self.t >= v["andes_trip_time_s"] - 1e-9:
            self.in_service[ss.GENROU.idx2uid(self.trip_idx)] = 0.0
        self.w = self._coi() - 1.0
        self.rocof_hz_per_s = (self.w - w0) * v["f_ref_hz"] / dt
        self.p_wind_mw = p_wind_mw
        self.p_hydro_mw = self._p_sync_mw()
        return self


def sfr_equivalent(grid: AndesGrid) -> dict:
    """The one-machine (sfr) grid values equivalent to an initialised ANDES grid: one steam unit
    (governor tgov1) with the synchronous machines' aggregate rating, inertia and governor.

    - rating S = sum Sn_i of the machines, H = sum H_i Sn_i / S (M = 2H in ANDES);
    - 1/R = sum (Sn_i / R_i) / S over the governed machines; T1, T2, T3 are the gain-weighted
      means; Dt the rating-weighted sum of Dt_i and the machines' own damping D_i;
    - valve limits: the governed machines' limits plus the ungoverned machines' fixed output;
    - the load is the case's generation at t = 0 (losses folded in: constant power, D_load 0),
      and the load step the same MW as the case's;
    - a generator trip: the aggregate is that of the machines that stay, and the trip is a load
      step of the tripped machine's output at its time (the centre of inertia leaves it out).
    """
    ss, v = grid.ss, grid.v
    g, tg = ss.GENROU, ss.TGOV1
    uid = {idx: i for i, idx in enumerate(g.idx.v)}
    stay = np.ones(g.n, bool)
    trip = grid.trip_idx
    if trip is not None:
        if v["load_step_pu"] or v["andes_trip_line"]:
            raise ValueError("the one-machine equivalent takes one event: a load step or a generator trip")
        stay[uid[trip]] = False
    sn = np.asarray(g.Sn.v, float) * stay
    s_mw = float(sn.sum())
    pe = np.asarray(g.Pe.v, float) * grid.sb_mva                  # MW at t = 0
    gov = np.array([uid[x] for x in tg.syn.v])
    on = stay[gov]
    k = sn[gov] / np.asarray(tg.R.vin, float) * on                 # MW per pu of speed
    wk = k / k.sum()
    free = np.setdiff1d(np.flatnonzero(stay), gov)
    fixed = float(pe[free].sum())
    vmax = (float(np.asarray(tg.VMAX.vin, float) @ sn[gov]) + fixed) / s_mw
    vmin = (float(np.asarray(tg.VMIN.vin, float) @ sn[gov]) + fixed) / s_mw
    p_sync0 = float(pe[stay].sum())
    p_gen0 = p_sync0 + grid.p_wind_mw
    event = ({"load_step_pu": float(pe[~stay].sum()) / p_gen0, "load_step_time_s": v["andes_trip_time_s"]} if trip
             else {"load_step_pu": v["load_step_pu"] * grid.p_load0_mw / p_gen0, "load_step_time_s": v["load_step_time_s"]})
    return {
        "grid_model": "sfr", "governor": "tgov1", "f_ref_hz": v["f_ref_hz"],
        "h_system_s": float(np.asarray(g.M.vin, float) / 2.0 @ sn) / s_mw,
        "wind_penetration": grid.p_wind_mw / p_gen0,
        "hydro_loading_pu": p_sync0 / s_mw,
        "d_load_pu": 0.0,
        "tgov1_r_pu": s_mw / float(k.sum()),
        "tgov1_t1_s": float(wk @ np.asarray(tg.T1.v, float)),
        "tgov1_t2_s": float(wk @ np.asarray(tg.T2.v, float)),
        "tgov1_t3_s": float(wk @ np.asarray(tg.T3.v, float)),
        "tgov1_vmax_pu": vmax, "tgov1_vmin_pu": vmin,
        "tgov1_dt_pu": (float(np.asarray(tg.Dt.vin, float) @ sn[gov]) + float(np.asarray(g.D.vin, float) @ sn)) / s_mw,
        **event,
    }


class AndesEquivalentGrid(Grid):
    """The one-machine grid whose values come from the ANDES case it stands for: at initialise
    the case is set up with the same farm power, and sfr_equivalent gives the values."""

    def __init__(self, values: dict):
        super().__init__(values)
        self.values = dict(values)

    def initialise(self, p_wind0_mw: float, t0: float = 0.0):
        self.equivalent = sfr_equivalent(AndesGrid(self.values).initialise(p_wind0_mw, t0))
        self.v.update({k: x for k, x in self.equivalent.items() if k in self.v})
        return super().initialise(p_wind0_mw, t0)


def make_grid(values: dict):
    """The grid of ``values['grid_model']``: sfr (sim_nodes.grid.Grid), andes, or andes_sfr."""
    model = values.get("grid_model", "sfr")
    if model in ("andes", "andes_sfr"):
        try:
            import andes  # noqa: F401
        except ImportError:
            raise ValueError(f"grid_model {model} needs ANDES: pip install -r requirements-andes.txt") from None
        return AndesGrid(values) if model == "andes" else AndesEquivalentGrid(values)
    return Grid(values)
