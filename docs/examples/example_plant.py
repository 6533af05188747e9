"""A plant for the gateway example (plant_gateway.py): a farm and a grid that wfc_ros does not
simulate, written apart from sim_nodes (numpy only, no import of wfc_ros).

- Turbines: a generic 2.0 MW, 90 m rotor make (not GE 1.5 MW, not NREL 5 MW). Power
  coefficient Cp(lambda, beta) of the analytical form used by MATLAB's generic wind turbine
  (c1..c6 = 0.5176, 116, 0.4, 5, 21, 0.0068; Cp max 0.48 at lambda 8.1), inertia H 4.5 s. Below
  rated speed the converter orders the MPPT torque law K omega^3; above it, a PI on the speed
  error pitches the blades. A fresh central P_ref replaces the order; the converter follows
  the order within 50 ms and 0.5 pu/s. Without a fresh P_ref the unit runs local droop
  (P_MPPT(omega) - K_df delta_f). Below omega_min it gives no more than P_MPPT.
- Groups: 30 turbines each, aggregated into one unit (60 MW), at their own mean winds: one
  above rated (its speed held by the pitch), two below. Hub wind: mean times (1 + I x), x a
  unit Ornstein-Uhlenbeck process (time constant 8 s), one per group, seeded.
- Grid: one reheat steam unit (Kundur, Power System Stability and Control, 1994, sec. 9.1
  and Example 12.x: governor T_G 0.2 s, steam chest 0.3 s, reheater 7 s, HP fraction 0.3,
  droop 5 %), H 5 s, load damping 1, 500 MVA, 400 MW of load at 50 Hz; a load step.

Time advances in 10 ms sub-steps (explicit Euler) of a 0.1 s control step.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

MODE_MPPT, MODE_DROOP, MODE_CENTRAL = 0, 1, 2   # TurbineGroupState.mode

# the make
RATED_MW = 2.0
RADIUS_M = 45.0
RHO_KG_M3 = 1.225
INERTIA_S = 4.5              # H of turbine and generator [s]
OMEGA_BASE_RAD_S = 1.53      # rotor speed of 1 pu [rad/s]; rated 1.2 pu (17.5 rpm)
OMEGA_RATED_PU, OMEGA_MIN_PU, OMEGA_MAX_PU = 1.2, 0.7, 1.3
P_MIN_PU, P_MAX_PU = 0.05, 1.1
CP = (0.5176, 116.0, 0.4, 5.0, 21.0, 0.0068)
LAMBDA_OPT, CP_MAX = 8.1, 0.48
PITCH_KP, PITCH_KI = 120.0, 30.0         # [deg/pu], [deg/(pu s)]
PITCH_MAX_DEG, PITCH_RATE_DEG_S = 27.0, 8.0
CONVERTER_TAU_S, CONVERTER_RATE_PU_S = 0.05, 0.5
AREA_M2 = np.pi * RADIUS_M ** 2
K_MPPT = 0.5 * RHO_KG_M3 * AREA_M2 * CP_MAX * (OMEGA_BASE_RAD_S * RADIUS_M / LAMBDA_OPT) ** 3 / (RATED_MW * 1e6)


def cp(lam, beta):
    inv = 1.0 / (lam + 0.08 * beta) - 0.035 / (beta ** 3 + 1.0)
    c1, c2, c3, c4, c5, c6 = CP
    return np.maximum(c1 * (c2 * inv - c3 * beta - c4) * np.exp(-c5 * inv) + c6 * lam, 0.0)


def p_mech_pu(omega_pu, v_mps, beta_deg):
    lam = omega_pu * OMEGA_BASE_RAD_S * RADIUS_M / np.maximum(v_mps, 0.1)
    return 0.5 * RHO_KG_M3 * AREA_M2 * cp(lam, beta_deg) * v_mps ** 3 / (RATED_MW * 1e6)


def p_mppt_pu(omega_pu):
    return np.clip(K_MPPT * omega_pu ** 3, 0.0, 1.0)


def p_avail_pu(v_mps):
    """The MPPT steady state at the hub wind: Cp max, capped at rated power."""
    return np.minimum(0.5 * RHO_KG_M3 * AREA_M2 * CP_MAX * v_mps ** 3 / (RATED_MW * 1e6), 1.0)


@dataclass
class Turbines:
    """The groups' aggregated units (one per group), vectorised over groups."""
    omega: np.ndarray
    beta: np.ndarray
    p_e: np.ndarray
    integ: np.ndarray = None

    def __post_init__(self):
        if self.integ is None:
            self.integ = self.beta / PITCH_KI

    def advance(self, v, order, h):
        """One sub-step of h seconds with the hub wind v and the power order held."""
        dp = np.clip(order - self.p_e, -CONVERTER_RATE_PU_S * h, CONVERTER_RATE_PU_S * h)
        self.p_e = self.p_e + dp * min(h / CONVERTER_TAU_S, 1.0)
        pm = p_mech_pu(self.omega, v, self.beta)
        self.omega = self.omega + h * (pm - self.p_e) / (2.0 * INERTIA_S * self.omega)
        err = self.omega - OMEGA_RATED_PU
        cmd = PITCH_KP * err + PITCH_KI * self.integ
        self.integ = self.integ + h * np.where((cmd > PITCH_MAX_DEG) & (err > 0) | (cmd < 0) & (err < 0), 0.0, err)
        target = np.clip(PITCH_KP * err + PITCH_KI * self.integ, 0.0, PITCH_MAX_DEG)
        self.beta = self.beta + np.clip(target - self.beta, -PITCH_RATE_DEG_S * h, PITCH_RATE_DEG_S * h)
        return pm


@dataclass
class Grid:
    """One reheat steam unit, the farm and the load: per-unit speed deviation w on 50 Hz."""
    s_mva: float = 500.0
    load_mw: float = 400.0
    h_s: float = 5.0
    d_load: float = 1.0
    droop: float = 0.05
    t_gov_s: float = 0.2
    t_chest_s: float = 0.3
    t_reheat_s: float = 7.0
    f_hp: float = 0.3
    w: float = 0.0
    p0_mw: float = 0.0
    x: np.ndarray = field(default_factory=lambda: np.zeros(3))   # valve, chest, reheater [MW]

    def start(self, p_wind_mw: float):
        self.p0_mw = self.load_mw - p_wind_mw
        self.x = np.full(3, self.p0_mw)

    def p_steam_mw(self) -> float:
        return self.f_hp * self.x[1] + (1.0 - self.f_hp) * self.x[2]

    def advance(self, p_wind_mw: float, load_mw: float, h: float):
        valve, chest, reheat = self.x
        target = min(max(self.p0_mw - self.s_mva * self.w / self.droop, 0.0), self.s_mva)
        p_load = load_mw * (1.0 + self.d_load * self.w)
        dw = (self.p_steam_mw() + p_wind_mw - p_load) / (2.0 * self.h_s * self.s_mva)
        self.x = self.x + h * np.array([(target - valve) / self.t_gov_s, (valve - chest) / self.t_chest_s,
                                        (chest - reheat) / self.t_reheat_s])
        self.w += h * dw


class ExamplePlant:
    """The farm and the grid, one control step at a time. ``sample()`` is what the gateway
    reports at t_k; ``step(orders)`` applies each group's P_ref (None: local droop) over
    [t_k, t_k+1]."""

    GROUP_WINDS_MPS = (11.0, 9.0, 7.5)
    TURBINES_PER_GROUP = 30

    def __init__(self, seed: int = 1, dt_s: float = 0.1, kdf_pu_per_hz: float = 0.2, load_step_pu: float = 0.05,
                 event_time_s: float = 60.5, turbulence: float = 0.06, substeps: int = 10):
        self.dt, self.kdf, self.substeps = dt_s, kdf_pu_per_hz, substeps
        self.group_ids = [1, 2, 3]
        self.v_mean = np.array(self.GROUP_WINDS_MPS)
        self.turb = turbulence
        self.rng = np.random.default_rng(seed)
        self.a_ou = np.exp(-dt_s / 8.0)
        self.x_ou = self.rng.standard_normal(3)
        self.event_time_s, self.load_step_pu = event_time_s, load_step_pu
        self.k = 0
        v = self.wind()
        omega = np.clip(LAMBDA_OPT * v / (OMEGA_BASE_RAD_S * RADIUS_M), OMEGA_MIN_PU, OMEGA_RATED_PU)
        pe = np.minimum(p_mppt_pu(omega), p_mech_pu(omega, v, 0.0))
        self.t = Turbines(omega, np.zeros(3), pe)
        self._settle_pitch(v)
        self.rating_mw = RATED_MW * self.TURBINES_PER_GROUP
        self.grid = Grid()
        self.grid.start(float(self.t.p_e.sum()) * self.rating_mw)
        self.order = self.t.p_e.copy()
        self.p_e_mean = self.t.p_e.copy()
        self.mode = np.full(3, MODE_DROOP)
        self.p_mech = p_mech_pu(self.t.omega, v, self.t.beta)

    def _settle_pitch(self, v):
        """Start in equilibrium: above rated, the pitch that holds rated speed at rated power."""
        for i in np.flatnonzero(p_mech_pu(OMEGA_RATED_PU, v, 0.0) > 1.0):
            lo, hi = 0.0, PITCH_MAX_DEG
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if p_mech_pu(OMEGA_RATED_PU, v[i], mid) > 1.0 else (lo, mid)
            self.t.beta[i], self.t.omega[i], self.t.p_e[i] = lo, OMEGA_RATED_PU, 1.0
            self.t.integ[i] = lo / PITCH_KI

    def wind(self):
        return self.v_mean * (1.0 + self.turb * self.x_ou)

    @property
    def time_s(self) -> float:
        return self.k * self.dt

    @property
    def delta_f_hz(self) -> float:
        return 50.0 * self.grid.w

    def load_mw(self, t: float) -> float:
        return self.grid.load_mw * (1.0 + (self.load_step_pu if t >= self.event_time_s - 1e-9 else 0.0))

    def sample(self) -> dict:
        """Each group's measurement at t_k (arrays of one unit) and the grid's."""
        v = self.wind()
        groups = {}
        for i, g in enumerate(self.group_ids):
            groups[g] = {"omega_r_pu": [self.t.omega[i]], "omega_g_pu": [self.t.omega[i]], "wind_speed_mps": [v[i]],
                         "pitch_deg": [self.t.beta[i]], "p_mech_pu": [self.p_mech[i]], "p_e_pu": [self.t.p_e[i]],
                         "p_e_mean_pu": [self.p_e_mean[i]], "p_mppt_pu": [float(p_mppt_pu(self.t.omega[i]))],
                         "p_ref_pu": [self.order[i]], "mode": [int(self.mode[i])],
                         "p_avail_pu": [float(p_avail_pu(v[i]))], "p_deload_pu": [float(p_avail_pu(v[i]))]}
        p_wind = float(self.t.p_e.sum()) * self.rating_mw
        return {"t_s": self.time_s, "k": self.k, "frequency_hz": 50.0 + self.delta_f_hz, "delta_f_hz": self.delta_f_hz,
                "p_wind_mw": p_wind, "p_load_mw": self.load_mw(self.time_s) * (1.0 + self.grid.d_load * self.grid.w),
                "p_steam_mw": self.grid.p_steam_mw(), "groups": groups}

    def local_order(self):
        """Local droop: the MPPT order less K_df delta_f, on the units' P bounds."""
        return np.clip(p_mppt_pu(self.t.omega) - self.kdf * self.delta_f_hz, P_MIN_PU, P_MAX_PU)

    def step(self, orders: dict):
        """Advance one control step: ``orders`` {group: P_ref [pu] or None}."""
        local = self.local_order()
        order = np.array([local[i] if orders.get(g) is None else float(orders[g])
                          for i, g in enumerate(self.group_ids)])
        self.mode = np.array([MODE_DROOP if orders.get(g) is None else MODE_CENTRAL for g in self.group_ids])
        order = np.clip(order, P_MIN_PU, P_MAX_PU)
        slow = self.t.omega < OMEGA_MIN_PU          # below omega_min: no support beyond MPPT
        order = np.where(slow, np.minimum(order, p_mppt_pu(self.t.omega)), order)
        v, h = self.wind(), self.dt / self.substeps
        pe_sum, pm = 0.0, self.p_mech
        for j in range(self.substeps):
            t = self.time_s + j * h
            pm = self.t.advance(v, order, h)
            self.grid.advance(float(self.t.p_e.sum()) * self.rating_mw, self.load_mw(t), h)
            pe_sum = pe_sum + self.t.p_e
        self.p_e_mean, self.p_mech, self.order = pe_sum / self.substeps, pm, order
        self.x_ou = self.a_ou * self.x_ou + np.sqrt(1.0 - self.a_ou ** 2) * self.rng.standard_normal(3)
        self.k += 1

    def response_10s(self, delta_pu: float = 0.02, seconds: float = 10.0) -> dict:
        """The plant's own 10 s response of each group's rotor speed to a P_ref step [pu/pu]:
        two copies of its turbines, the order held and held + delta, the wind frozen, the
        pitch loop acting."""
        v = self.wind()
        out = {}
        for i, g in enumerate(self.group_ids):
            runs = []
            for d in (0.0, delta_pu):
                t = copy.deepcopy(self.t)
                order = self.order.copy()
                order[i] += d
                for _ in range(int(round(seconds / self.dt)) * self.substeps):
                    t.advance(v, order, self.dt / self.substeps)
                runs.append(t.omega[i])
            out[g] = float((runs[1] - runs[0]) / delta_pu)
        return out
