"""Grid frequency: one hydro synchronous machine with an IEEEG2 governor, a frequency
dependent load and the wind farm (which adds no inertia), aggregated as a system frequency
response model (Anderson & Mirheydar 1990).

    2 H dw/dt = (P_hydro + P_wind - P_load) / S_hydro,        w = f / f_ref - 1
    P_load = P_load0 (1 + step(t)) (1 + D_load w)
    IEEEG2:  gate = clip(P_gate0 - K (1 + s T2) / ((1 + s T1)(1 + s T3)) w, Pmin, Pmax)
             P_hydro = S_hydro (1 - s T4) / (1 + 0.5 s T4) gate          (water column)

``governor: tgov1`` replaces the hydro unit by a steam unit (TGOV1, as in PSS/E and ANDES), for
one-machine equivalents of a thermal test system (sim_nodes.grid_andes.sfr_equivalent):

    valve = clip(1 / (1 + s T1) (P_gate0 - w / R), Vmin, Vmax)            (anti-windup lag)
    P_sync = S ((1 + s T2) / (1 + s T3) valve - Dt w)

The system is sized from the wind farm's output at t = 0: the load is P_wind0 / penetration,
the hydro unit supplies the rest at ``hydro_loading_pu`` of its rating. Each control step is
integrated by RK4 sub-steps, the gate limits applied in every stage, with a sub-step boundary at
the load step.
"""
from __future__ import annotations

from wfc_ros.core.params import Param

GRID_PARAMS = (
    Param("f_ref_hz", 50.0, "Hz", "nominal frequency f_ref (eq. 25)", "paper IV.B (49.3 Hz nadir)", lo=1.0),
    Param("h_system_s", 4.0, "s", "inertia constant of the hydro machine on its rating", "Anderson & Mirheydar 1990, typical 4 s", lo=0.5, hi=15.0),
    Param("d_load_pu", 1.0, "pu/pu", "load frequency dependence: 1 % of load per 1 % of frequency", "Anderson & Mirheydar 1990", lo=0.0, hi=5.0),
    Param("wind_penetration", 0.53, "", "share of the load the wind farm supplies at t = 0", "paper IV.A", lo=0.01, hi=0.95),
    Param("hydro_loading_pu", 0.8, "pu", "hydro output at t = 0 on its rating (sets the rating)", "our choice", lo=0.1, hi=1.0),
    Param("gov_k", 20.0, "pu/pu", "IEEEG2 gain K (1/droop)", "OpenIPSL IEEEG2 defaults", lo=1.0, hi=50.0),
    Param("gov_t1_s", 50.0, "s", "IEEEG2 lag T1", "OpenIPSL IEEEG2 defaults", lo=0.01, hi=100.0),
    Param("gov_t2_s", 5.0, "s", "IEEEG2 lead T2", "OpenIPSL IEEEG2 defaults", lo=0.0, hi=20.0),
    Param("gov_t3_s", 1.0, "s", "IEEEG2 lag T3", "OpenIPSL IEEEG2 defaults", lo=0.01, hi=5.0),
    Param("gov_t4_s", 1.5, "s", "water starting time T4", "OpenIPSL IEEEG2 defaults", lo=0.01, hi=5.0),
    Param("gov_pmax_pu", 1.043, "pu", "gate upper limit", "OpenIPSL IEEEG2 defaults", lo=0.1, hi=1.5),
    Param("gov_pmin_pu", 0.09, "pu", "gate lower limit", "OpenIPSL IEEEG2 defaults", lo=0.0, hi=0.5),
    Param("load_step_pu", 0.05, "pu", "load step as a share of the initial load", "paper IV.B (5 %)", lo=-0.5, hi=0.5),
    Param("load_step_time_s", 0.5, "s", "time of the load step", "paper IV.B (0.5 s)", lo=0.0),
    Param("grid_substep_s", 0.005, "s", "integration sub-step of the grid", "our choice: RK4 at 5 ms is within 0.1 mHz of forward Euler at 0.1 ms (test_grid.py)", lo=1e-5, hi=0.05),
    Param("governor", "ieeeg2", "", "ieeeg2: a hydro unit (IEEEG2 and its water column); tgov1: a steam unit (TGOV1), for one-machine equivalents of thermal test systems", "issue 17 (cross-check with ANDES)", choices=("ieeeg2", "tgov1")),
    Param("tgov1_r_pu", 0.05, "pu/pu", "TGOV1 droop R on the machine's rating", "ANDES 2.0 / PSS/E TGOV1 default", lo=0.005, hi=1.0),
    Param("tgov1_t1_s", 0.1, "s", "TGOV1 valve time constant T1", "ANDES 2.0 TGOV1 default", lo=0.01, hi=10.0),
    Param("tgov1_t2_s", 0.2, "s", "TGOV1 lead time constant T2", "ANDES 2.0 TGOV1 default", lo=0.0, hi=50.0),
    Param("tgov1_t3_s", 10.0, "s", "TGOV1 lag time constant T3 (reheater)", "ANDES 2.0 TGOV1 default", lo=0.01, hi=50.0),
    Param("tgov1_vmax_pu", 1.2, "pu", "TGOV1 valve upper limit", "ANDES 2.0 TGOV1 default", lo=0.1, hi=2.0),
    Param("tgov1_vmin_pu", 0.0, "pu", "TGOV1 valve lower limit", "ANDES 2.0 TGOV1 default", lo=0.0, hi=1.0),
    Param("tgov1_dt_pu", 0.0, "pu/pu", "TGOV1 turbine damping Dt (with the machines' own damping D in an equivalent)", "ANDES 2.0 TGOV1 default", lo=0.0, hi=50.0),
)


class GridOutputs:
    """What every grid backend reports from its per-unit speed deviation ``w`` (eq. 25)."""

    @property
    def frequency_hz(self) -> float:
        return self.v["f_ref_hz"] * (1.0 + self.w)

    @property
    def delta_f_hz(self) -> float:
        return self.v["f_ref_hz"] * self.w


class Grid(GridOutputs):
    """Scalar frequency model integrated over a control step in sub-steps."""

    def __init__(self, values: dict):
        self.v = {p.name: values.get(p.name, p.default) for p in GRID_PARAMS}
        self.t = 0.0
        self.w = 0.0
        self.p_wind_mw = 0.0
        self.initialised = False

    def initialise(self, p_wind0_mw: float, t0: float = 0.0):
        v = self.v
        if p_wind0_mw <= 0.0:
            raise ValueError("the wind farm must produce power at t = 0 to size the grid")
        self.p_load0_mw = p_wind0_mw / v["wind_penetration"]
        p_hydro0 = self.p_load0_mw - p_wind0_mw
        self.s_hydro_mw = p_hydro0 / v["hydro_loading_pu"]
        self.gate0 = v["hydro_loading_pu"]
        self.t = t0
        self.w = 0.0
        self.x_lag1 = 0.0  # 1/(1 + s T1) of w
        self.x_lag3 = 0.0  # lead-lag internal state
        self.x_water = self.gate0  # water column state
        self.p_hydro_mw = p_hydro0
        self.p_wind_mw = p_wind0_mw
        self.rocof_hz_per_s = 0.0
        self.initialised = True
        if v["governor"] == "tgov1":
            self.x_lag1 = self.gate0    # valve position
            self.x_lag3 = self.gate0    # lead-lag state
            self._rates = self._rates_tgov1
            self._c = (1.0 / v["tgov1_r_pu"], self.gate0, v["tgov1_vmin_pu"], v["tgov1_vmax_pu"], v["tgov1_t1_s"],
                       v["tgov1_t2_s"] / v["tgov1_t3_s"], v["tgov1_t3_s"], v["tgov1_dt_pu"], self.s_hydro_mw,
                       self.p_load0_mw * (1.0 + v["load_step_pu"]), self.p_load0_mw, v["d_load_pu"],
                       2.0 * v["h_system_s"] * self.s_hydro_mw)
            return self
        t2, t3 = v["gov_t2_s"], v["gov_t3_s"]
        self._c = (t2 / t3, 1.0 - t2 / t3, v["gov_k"], self.gate0, v["gov_pmin_pu"], v["gov_pmax_pu"],
                   self.s_hydro_mw, self.p_load0_mw * (1.0 + v["load_step_pu"]), self.p_load0_mw, v["d_load_pu"],
                   2.0 * v["h_system_s"] * self.s_hydro_mw, v["gov_t1_s"], t3, 0.5 * v["gov_t4_s"])
        return self

    def p_load_mw(self, t: float, w: float) -> float:
        v = self.v
        step = v["load_step_pu"] if t >= v["load_step_time_s"] - 1e-9 else 0.0
        return self.p_load0_mw * (1.0 + step) * (1.0 + v["d_load_pu"] * w)

    def _rates(self, x, p_wind_mw: float, step_on: bool):
        """d/dt of (w, x1, x3, x_water) and the hydro power [MW], gate limits applied."""
        lead, lag, k, gate0, pmin, pmax, s_mw, load_on, load_off, d_load, two_hs, t1, t3, half_t4 = self._c
        w, x1, x3, xw = x
        y = lead * x1 + lag * x3       # lead-lag (1 + s T2)/(1 + s T3) on x1 = w / (1 + s T1)
        gate = min(max(gate0 - k * y, pmin), pmax)
        p_h = s_mw * (3.0 * xw - 2.0 * gate)   # water column (1 - s T4)/(1 + 0.5 s T4)
        load = (load_on if step_on else load_off) * (1.0 + d_load * w)
        acc = (p_h + p_wind_mw - load) / two_hs
        return (acc, (w - x1) / t1, (x1 - x3) / t3, (gate - xw) / half_t4), p_h

    def _rates_tgov1(self, x, p_wind_mw: float, step_on: bool):
        """d/dt of (w, valve, lead-lag state, unused) and the steam unit's power [MW]."""
        gain, p0, vmin, vmax, t1, lead, t3, dt_pu, s_mw, load_on, load_off, d_load, two_hs = self._c
        w, xv, xl, _ = x
        valve = min(max(xv, vmin), vmax)
        dv = (p0 - gain * w - valve) / t1
        if (valve >= vmax and dv > 0.0) or (valve <= vmin and dv < 0.0):
            dv = 0.0                       # anti-windup: the valve stays at its limit
        p_s = s_mw * (lead * (valve - xl) + xl - dt_pu * w)
        load = (load_on if step_on else load_off) * (1.0 + d_load * w)
        return ((p_s + p_wind_mw - load) / two_hs, dv, (valve - xl) / t3, 0.0), p_s

    def _substeps(self, dt: float) -> list[tuple[float, float]]:
        """(start, length) of the sub-steps of [t, t + dt]; one that would straddle the load
        step is split there, so that the step acts exactly at its time."""
        n = max(1, int(round(dt / self.v["grid_substep_s"])))
        h = dt / n
        ts = self.v["load_step_time_s"]
        out = []
        for i in range(n):
            a, b = self.t + i * h, self.t + (i + 1) * h
            if a + 1e-12 < ts < b - 1e-12:
                out += [(a, ts - a), (ts, b - ts)]
            else:
                out.append((a, h))
        return out

    def _advance(self, x, h: float, p_wind_mw: float, on: bool):
        """One sub-step of the classical Runge-Kutta method, the governor limits in every stage
        (test_grid.py holds it to a 0.1 ms forward-Euler reference)."""
        rates = self._rates
        (d1, d2, d3, d4), _ = rates(x, p_wind_mw, on)
        x1, x2, x3, x4 = x
        hh = 0.5 * h
        (e1, e2, e3, e4), _ = rates((x1 + hh * d1, x2 + hh * d2, x3 + hh * d3, x4 + hh * d4), p_wind_mw, on)
        (f1, f2, f3, f4), _ = rates((x1 + hh * e1, x2 + hh * e2, x3 + hh * e3, x4 + hh * e4), p_wind_mw, on)
        (g1, g2, g3, g4), _ = rates((x1 + h * f1, x2 + h * f2, x3 + h * f3, x4 + h * f4), p_wind_mw, on)
        h6 = h / 6.0
        return (x1 + h6 * (d1 + 2.0 * e1 + 2.0 * f1 + g1), x2 + h6 * (d2 + 2.0 * e2 + 2.0 * f2 + g2),
                x3 + h6 * (d3 + 2.0 * e3 + 2.0 * f3 + g3), x4 + h6 * (d4 + 2.0 * e4 + 2.0 * f4 + g4))

    def integrate(self, dt: float, p_wind_mw: float):
        """Advance dt with the wind farm's electrical power held at p_wind_mw."""
        x = (self.w, self.x_lag1, self.x_lag3, self.x_water)
        w0 = self.w
        ts = self.v["load_step_time_s"]
        valve = (self.v["tgov1_vmin_pu"], self.v["tgov1_vmax_pu"]) if self.v["governor"] == "tgov1" else None
        for a, h in self._substeps(dt):
            on = a + 0.5 * h >= ts   # the load over this sub-step (it never straddles the step)
            x = self._advance(x, h, p_wind_mw, on)
            if valve:        # anti-windup: the valve state itself stays within its limits
                x = (x[0], min(max(x[1], valve[0]), valve[1]), x[2], x[3])
        self.t += dt
        self.w, self.x_lag1, self.x_lag3, self.x_water = x
        _, self.p_hydro_mw = self._rates(x, p_wind_mw, self.t >= ts - 1e-9)
        self.rocof_hz_per_s = (self.w - w0) * self.v["f_ref_hz"] / dt
        self.p_wind_mw = p_wind_mw
