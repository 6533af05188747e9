"""Electromechanical DFIG model of section II of the paper, vectorised over units.

A *unit* is one DFIG or an aggregated group of identical DFIGs; every quantity is per unit
of one unit's rating, so the equations are the same for both. Sources of the numbers:
Miller, Price, Sanchez-Gasca, "Dynamic modeling of GE 1.5 and 3.6 wind turbine-generators",
GE report 2003 (Miller, Price, Sanchez-Gasca).

State per unit: rotor speed omega_r, generator speed omega_g, shaft twist delta (eqs. 3-5),
electrical power p_e (eq. 8 with converter lag and rate limit), pitch angle theta and the
pitch controller's integral (Fig. 3).
"""
from __future__ import annotations

import copy
import math
from dataclasses import field, make_dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from wfc_ros.core.params import Param

# GE 1.5 MW power coefficient cp(lambda, theta) = sum_ij a_ij theta^i lambda^j,
# valid for lambda in [3, 15], theta in degrees (GE report, table in model-data.md).
CP_ALPHA = np.array([
    [-4.1909e-1, 2.1808e-1, -1.2406e-2, -1.3365e-4, 1.1524e-5],
    [-6.7606e-2, 6.0405e-2, -1.3934e-2, 1.0683e-3, -2.3895e-5],
    [1.5727e-2, -1.0996e-2, 2.1495e-3, -1.4855e-4, 2.7937e-6],
    [-8.6018e-4, 5.7051e-4, -1.0479e-4, 5.9924e-6, -8.9194e-8],
    [1.4787e-5, -9.4839e-6, 1.6167e-6, -7.1535e-8, 4.9686e-10],
])
LAMBDA_MIN, LAMBDA_MAX = 3.0, 15.0

DFIG_PARAMS = (
    Param("h_turbine_s", 4.33, "s", "turbine (rotor) inertia constant H_R, eq. 3", "GE 2003", lo=0.1, lo_open=True),
    Param("h_generator_s", 0.62, "s", "generator inertia constant H_G, eq. 4", "GE 2003", lo=0.01, lo_open=True),
    Param("k_shaft_pu_per_rad", 1.11, "pu/rad", "shaft stiffness K_s", "GE 2003", lo=0.0, lo_open=True),
    Param("d_shaft_pu", 1.5, "pu", "shaft damping on omega_r - omega_g", "GE 2003", lo=0.0),
    Param("omega_base_rad_per_s", 2 * math.pi * 60 / 3, "rad/s", "base electrical speed in the twist equation (eq. 5)", "GE 2003", lo=0.0, lo_open=True),
    Param("tip_speed_coeff", 56.6, "m/s per pu", "lambda = coeff * omega_r / v (eq. 2, per-unit form)", "GE 2003", lo=0.0, lo_open=True),
    Param("aero_power_coeff", 0.00159, "pu s^3/m^3", "P_m = coeff * cp * v^3 (eq. 1): 0.5 rho A / 1.5 MW", "model-data.md, derived", lo=0.0, lo_open=True),
    Param("omega_rated_pu", 1.2, "pu", "rated rotor speed; pitch speed reference", "GE 2003", lo=0.5, hi=2.0),
    Param("omega_min_pu", 0.7, "pu", "below this speed a unit gives no support beyond MPPT (30 % slip)", "DFIG slip range; our choice", lo=0.3, hi=1.2),
    Param("omega_max_pu", 1.3, "pu", "rotor speed limit used by controllers", "DFIG slip range; our choice", lo=1.0, hi=2.0),
    Param("p_min_pu", 0.1, "pu", "lowest power order", "GE 2003 torque loop limits", lo=0.0, hi=1.0),
    Param("p_max_pu", 1.12, "pu", "highest power order", "GE 2003 torque loop limits", lo=0.5, hi=1.5),
    Param("p_rate_pu_per_s", 0.45, "pu/s", "power order rate limit", "GE 2003", lo=0.0, lo_open=True),
    Param("t_power_s", 0.05, "s", "converter power lag (P_e follows P_ref, eq. 8)", "GE 2003", lo=0.001),
    Param("pitch_kp_deg_per_pu", 150.0, "deg/pu", "pitch speed-error proportional gain Kpp", "GE 2003", lo=0.0),
    Param("pitch_ki_deg_per_pu_s", 25.0, "deg/(pu s)", "pitch speed-error integral gain Kip", "GE 2003", lo=0.0),
    Param("pitch_kpc_deg_per_pu", 3.0, "deg/pu", "pitch compensation proportional gain Kpc on P_ord - 1", "GE 2003", lo=0.0),
    Param("pitch_kic_deg_per_pu_s", 30.0, "deg/(pu s)", "pitch compensation integral gain Kic", "GE 2003", lo=0.0),
    Param("pitch_lag_s", 0.3, "s", "pitch actuator time constant Tp (Fig. 3)", "GE 2003", lo=0.01),
    Param("pitch_rate_deg_per_s", 10.0, "deg/s", "pitch rate limit", "GE 2003", lo=0.1),
    Param("pitch_max_deg", 27.0, "deg", "pitch angle upper limit", "GE 2003", lo=1.0, hi=90.0),
    Param("substep_s", 0.01, "s", "integration sub-step inside a control step (torsional mode ~1.8 Hz)", "our choice, see test_dfig", lo=1e-4, hi=0.05),
    Param("turbine_model", "ge_1.5mw", "", "turbine make: ge_1.5mw (GE 1.5 MW, the paper's) or nrel_5mw (NREL 5 MW reference turbine, its Cp table and baseline controller); a make's own values (TURBINE_MAKES) replace the defaults of the parameters a scenario does not set", "paper; NREL/TP-500-38060; NREL ROSCO", choices=("ge_1.5mw", "nrel_5mw")),
    Param("speed_control", "ge", "", "MPPT speed controller: ge (GE's: speed reference omega_ref(P_e), lagged 5 s, and a PI torque loop on omega_g, which also drives the pitch's speed error); static (the paper's Section II MPPT law: the power order P_MPPT(omega_r) of the MPPT curve, which P_e follows, eq. 8, and to which droop adds, eq. 24; config/paper_case.yaml); nrel (the NREL 5 MW baseline torque law: k omega^3, a 10 %-slip ramp, rated power from 99 % of rated speed)", "ge: GE 2003, OpenIPSL GE Type_3 Turbine_Model; static: paper sec. II, eqs. 8, 24; nrel: NREL/TP-500-38060 sec. 7.1", choices=("static", "ge", "nrel")),
    Param("pitch_gain_schedule_deg", 0.0, "deg", "pitch PI gains scaled by 1 / (1 + theta / this); 0 = no scheduling", "NREL/TP-500-38060 sec. 7.2 (theta_K 6.302336 deg); GE: none", lo=0.0),
    Param("torque_kp_pu_per_pu", 3.0, "pu/pu", "torque loop proportional gain Kptrq on omega_g - omega_ref", "GE 2003 (Kptrq); OpenIPSL GE_WT", lo=0.0),
    Param("torque_ki_pu_per_pu_s", 0.6, "pu/(pu s)", "torque loop integral gain Kitrq", "GE 2003 (Kitrq); OpenIPSL GE_WT", lo=0.0),
    Param("speed_ref_lag_s", 5.0, "s", "first-order lag of the speed reference omega_ref(P_e)", "GE 2003; OpenIPSL Turbine_Model (integrator k = 1/5)", lo=0.01),
    Param("speed_ref_knee_p_pu", 0.75, "pu", "omega_ref = -0.67 P^2 + 1.42 P + 0.51 below this power, omega_rated above", "GE 2003", lo=0.1, hi=1.0),
    Param("reserve_pu", 0.0, "", "share of the available power held back as reserve (deloading; 0: MPPT). The unit orders (1 - reserve) P_avail: it over-speeds, and pitches where the speed would pass omega_max_pu", "RfG (EU 2016/631) FSM needs a reserve; value per scenario", lo=0.0, hi=0.5),
    Param("central_order", "follow_mppt", "", "how a unit applies a central P_ref within its 0.1 s step: hold (the commanded value, held); follow_mppt (the commanded value plus the movement of the unit's own MPPT order since the step's start, as local droop follows it)", "issue 17: held orders lag GE's torque loop within the step; follow_mppt lifted the MPC nadir on development seeds 27-46 (docs/results.md, Kundur)", choices=("hold", "follow_mppt")),
    Param("p_avail_filter_s", 5.0, "s", "first-order filter of the available-power estimate P_avail(v) at the measured hub wind (p_avail_estimate)", "our choice: the deloaded order follows the wind's slow part, the rotor takes the rest", lo=0.01, hi=120.0),
    Param("p_avail_estimate", "power_curve", "", "the available-power curve P_avail(v) at the measured hub wind: power_curve (the MPPT steady state, what the unit's speed controller produces there) or cp_max (the most the rotor converts there at zero pitch, over omega_min..omega_max, capped at rated power: the headroom a deloaded unit reaches by unpitching)", "issue 14: GE's speed reference runs below the cp optimum, so its power curve is 7-10 % below cp_max at 6-11 m/s (docs/results.md)", choices=("power_curve", "cp_max"), research="experiments/available_power"),
)


class _DfigParamsMethods:
    @classmethod
    def from_params(cls, values: dict) -> "DfigParams":
        return cls(**{p.name: values[p.name] for p in DFIG_PARAMS if p.name in values})

    @classmethod
    def for_make(cls, turbine_model: str, **overrides) -> "DfigParams":
        """A make's parameters (TURBINE_MAKES), with ``overrides``."""
        return cls.from_params(make_values({"turbine_model": turbine_model, **overrides}, set(overrides)))


# One unit's DFIG parameters: a frozen dataclass whose fields and defaults are DFIG_PARAMS (one
# source of truth for the nodes, the scenario files and the simulator).
DfigParams = make_dataclass(
    "DfigParams", [(prm.name, prm.kind, field(default=prm.default)) for prm in DFIG_PARAMS],
    bases=(_DfigParamsMethods,), frozen=True)
DfigParams.__module__ = __name__


_POWERS = np.arange(5.0)


def cp_ge(lam: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    """GE cp(lambda, theta), lambda clipped to the fit's range [3, 15], cp >= 0. The double
    sum as two small matrix products (the plant's hottest line: a few numpy calls per
    sub-step instead of one per term)."""
    lam = np.clip(lam, LAMBDA_MIN, LAMBDA_MAX)
    rows = (lam[..., None] ** _POWERS) @ CP_ALPHA.T          # rows[..., i] = sum_j a_ij lambda^j
    if not theta_deg.any():  # below rated: theta = 0, only the i = 0 row contributes
        cp = rows[..., 0]
    else:
        cp = np.einsum("...i,...i->...", rows, np.asarray(theta_deg, float)[..., None] ** _POWERS)
    return np.maximum(cp, 0.0)


# NREL 5 MW Cp(lambda, theta) table (sim_nodes/data/cp_nrel5mw.txt, from NREL ROSCO), bilinear.
_CP_NREL_FILE = Path(__file__).with_name("data") / "cp_nrel5mw.txt"


@lru_cache(maxsize=1)
def nrel5mw_cp_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pitch [deg], tip-speed ratio, Cp (tsr, pitch)) of the NREL 5 MW table."""
    rows = [l.split() for l in _CP_NREL_FILE.read_text().splitlines() if l.strip() and not l.startswith("#")]
    pitch, tsr = np.array(rows[0], float), np.array(rows[1], float)
    cp = np.array(rows[2:], float)
    if cp.shape != (tsr.size, pitch.size):
        raise ValueError(f"{_CP_NREL_FILE}: Cp table is {cp.shape}, axes {tsr.size} x {pitch.size}")
    return pitch, tsr, cp


def cp_nrel5mw(lam: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    """NREL 5 MW cp(lambda, theta), bilinear in the published table (a uniform grid),
    lambda and theta clipped to its range, cp >= 0."""
    pitch, tsr, cp = nrel5mw_cp_table()
    x = (np.clip(lam, tsr[0], tsr[-1]) - tsr[0]) / (tsr[1] - tsr[0])
    y = (np.clip(np.broadcast_to(theta_deg, np.shape(lam)), pitch[0], pitch[-1]) - pitch[0]) / (pitch[1] - pitch[0])
    i = np.minimum(x.astype(int), tsr.size - 2)
    j = np.minimum(y.astype(int), pitch.size - 2)
    fx, fy = x - i, y - j
    c = (cp[i, j] * (1 - fx) * (1 - fy) + cp[i + 1, j] * fx * (1 - fy)
         + cp[i, j + 1] * (1 - fx) * fy + cp[i + 1, j + 1] * fx * fy)
    return np.maximum(c, 0.0)


# The NREL 5 MW reference turbine in this model's per unit: power base 5 MW, rotor speed base
# rated / 1.2 = 10.083 rpm = 1.05592 rad/s (so that rated speed is 1.2 pu, as GE's), generator
# speed base 97 x that. From NREL/TP-500-38060 (Jonkman et al. 2009): R 63 m, rotor inertia
# 38 759 227 kg m^2 (H = J w^2 / 2 S), generator 534.116 kg m^2 at the HSS, drivetrain stiffness
# 867 637 000 N m/rad and damping 6 215 000 N m s/rad at the LSS (per unit on this model's
# electrical twist base), max torque 110 % and torque rate 15 000 N m/s (of 43 094 N m), pitch
# rate 8 deg/s, no minimum torque above cut-in (regions 1 and 1.5 are not modelled), PI gains KP 0.01882681 s and KI 0.008068634 on the HSS speed (x 102.424 rad/s
# per pu, in deg) scheduled with theta_K 6.302336 deg, no power compensation. The actuator lag
# is our choice (the baseline assumes an ideal one); the pitch range is the Cp table's.
_W_ROTOR_BASE = 12.1 * 2 * math.pi / 60 / 1.2
_W_GEN_BASE = 97.0 * _W_ROTOR_BASE
_NREL_S_W = 5.0e6
_NREL_T_BASE = _NREL_S_W / _W_ROTOR_BASE
_GE_TWIST_BASE = 2 * math.pi * 60 / 3
TURBINE_MAKES = {
    "ge_1.5mw": {},
    "nrel_5mw": {
        "h_turbine_s": 0.5 * 38_759_227 * _W_ROTOR_BASE ** 2 / _NREL_S_W,
        "h_generator_s": 0.5 * 534.116 * _W_GEN_BASE ** 2 / _NREL_S_W,
        "k_shaft_pu_per_rad": 867_637_000 * _W_ROTOR_BASE / (_GE_TWIST_BASE * _NREL_T_BASE),
        "d_shaft_pu": 6_215_000 * _W_ROTOR_BASE / _NREL_T_BASE,
        "tip_speed_coeff": 63.0 * _W_ROTOR_BASE,
        "aero_power_coeff": 0.5 * 1.225 * math.pi * 63.0 ** 2 / _NREL_S_W,
        "p_min_pu": 0.0,
        "p_max_pu": 1.1,
        "p_rate_pu_per_s": 15_000 / 43_093.55,
        "pitch_kp_deg_per_pu": 0.01882681 * _W_GEN_BASE * 180 / math.pi,
        "pitch_ki_deg_per_pu_s": 0.008068634 * _W_GEN_BASE * 180 / math.pi,
        "pitch_kpc_deg_per_pu": 0.0,
        "pitch_kic_deg_per_pu_s": 0.0,
        "pitch_lag_s": 0.1,
        "pitch_rate_deg_per_s": 8.0,
        "pitch_max_deg": 24.0,
        "pitch_gain_schedule_deg": 6.302336,
        "speed_control": "nrel",
    },
}
SPEED_CONTROLS = {"ge_1.5mw": ("ge", "static"), "nrel_5mw": ("nrel",)}
# NREL baseline torque law in this per unit (ROSCO's VS_Rgn2K = 2.31055 N m/(rad/s)^2 at the
# HSS, the optimum of the same Cp table): P = k omega^3 in region 2; region 2.5 a straight
# torque line of an induction machine with 10 % slip that reaches rated power at 99 % of rated
# speed; rated power above.
NREL_K_PU = 2.31055 * _W_GEN_BASE ** 3 / _NREL_S_W
NREL_RGN3_OMEGA_PU = 0.99 * 1.2
NREL_SYNC_OMEGA_PU = NREL_RGN3_OMEGA_PU / 1.1


def p_mppt_nrel(omega_r_pu) -> np.ndarray:
    """The NREL 5 MW baseline power order [pu] at rotor speed omega_r [pu]: the larger of the
    region-2 law and the region-2.5 line (negative below its synchronous speed), at most rated."""
    w = np.asarray(omega_r_pu, float)
    ramp = (w - NREL_SYNC_OMEGA_PU) / (NREL_RGN3_OMEGA_PU - NREL_SYNC_OMEGA_PU) * w / NREL_RGN3_OMEGA_PU
    return np.minimum(np.maximum(NREL_K_PU * w ** 3, ramp), 1.0)


def make_values(values: dict, explicit) -> dict:
    """values with the make's own (TURBINE_MAKES[values['turbine_model']]) for every name not in
    ``explicit`` (the names a scenario or a node's parameters set); ValueError for a speed
    controller of another make."""
    make = values.get("turbine_model", "ge_1.5mw")
    out = {**values, **{k: v for k, v in TURBINE_MAKES[make].items() if k not in explicit}}
    if "speed_control" in out and out["speed_control"] not in SPEED_CONTROLS[make]:
        raise ValueError(f"speed_control '{out['speed_control']}' is not a controller of turbine_model "
                         f"'{make}' (it has {list(SPEED_CONTROLS[make])})")
    return out


# MPPT characteristic. GE's torque controller (speed_control "ge", the default) tracks
# omega_ref(P_e) = -0.67 P^2 + 1.42 P + 0.51 (P < 0.75), lagged 5 s, with a PI loop on
# omega_g; above 0.75 pu the loop holds the rated 1.2 pu. The paper's Section II law
# (speed_control "static") orders P_MPPT(omega_r) on the same curve: the inverse of omega_ref
# up to 1.17 pu, then a straight ramp to 1 pu at 1.2 pu.
_MPPT_A, _MPPT_B, _MPPT_C = -0.67, 1.42, 0.51
MPPT_KNEE_OMEGA_PU = 1.17


def _ge_inverse(omega):
    disc = _MPPT_B * _MPPT_B + 4.0 * _MPPT_A * (omega - _MPPT_C)
    return (-_MPPT_B + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * _MPPT_A)


MPPT_KNEE_P_PU = float(_ge_inverse(MPPT_KNEE_OMEGA_PU))


def ge_speed_reference(p_e_pu, p: "DfigParams"):
    """GE's speed reference [pu] for electrical power P_e: -0.67 P^2 + 1.42 P + 0.51 below
    speed_ref_knee_p_pu, the rated speed above (before its lag)."""
    pe = np.asarray(p_e_pu, float)
    return np.where(pe >= p.speed_ref_knee_p_pu, p.omega_rated_pu, (_MPPT_A * pe + _MPPT_B) * pe + _MPPT_C)


def p_mppt_pu(omega_r_pu: np.ndarray, omega_rated_pu: float = 1.2) -> np.ndarray:
    """Local MPPT power order [pu] at rotor speed omega_r [pu]."""
    w = np.asarray(omega_r_pu, dtype=float)
    low = _ge_inverse(np.clip(w, _MPPT_C, MPPT_KNEE_OMEGA_PU))
    slope = (1.0 - MPPT_KNEE_P_PU) / (omega_rated_pu - MPPT_KNEE_OMEGA_PU)
    ramp = MPPT_KNEE_P_PU + slope * (w - MPPT_KNEE_OMEGA_PU)
    return np.where(w <= MPPT_KNEE_OMEGA_PU, low, np.minimum(ramp, 1.0))


def bisect_decreasing(g, lo, hi, iterations: int = 60) -> np.ndarray:
    """Elementwise root of g (positive below the root, negative above) in [lo, hi]."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        up = g(mid) > 0
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    return 0.5 * (lo + hi)


def cp_function(p: DfigParams):
    """The make's cp(lambda, theta)."""
    return cp_nrel5mw if p.turbine_model == "nrel_5mw" else cp_ge


def static_mppt(p: DfigParams):
    """The power order as a function of omega_r of the static controllers ('static', 'nrel')."""
    return p_mppt_nrel if p.speed_control == "nrel" else (lambda w: p_mppt_pu(w, p.omega_rated_pu))


def aero_power_pu(p: DfigParams, omega_r, v_mps, theta_deg):
    lam = p.tip_speed_coeff * omega_r / v_mps
    return p.aero_power_coeff * cp_function(p)(lam, np.asarray(theta_deg, float)) * (v_mps * v_mps * v_mps)


def shaft_discretisation(p: DfigParams, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of the linear two-mass shaft (eqs. 3-5, with damping).

    x = [omega_r, omega_g, delta], u = [t_m, t_e]:  x+ = Phi x + Gamma u.
    Exact for the linear part, so the stiff torsional mode is stable at any sub-step.
    """
    hr, hg, k, d, wb = (2 * p.h_turbine_s, 2 * p.h_generator_s, p.k_shaft_pu_per_rad,
                        p.d_shaft_pu, p.omega_base_rad_per_s)
    a = np.array([[-d / hr, d / hr, -k / hr],
                  [d / hg, -d / hg, k / hg],
                  [wb, -wb, 0.0]])
    b = np.array([[1 / hr, 0.0], [0.0, -1 / hg], [0.0, 0.0]])
    m = np.zeros((5, 5))
    m[:3, :3] = a
    m[:3, 3:] = b
    e = expm(m * h)
    return e[:3, :3], e[:3, 3:]


MODE_MPPT, MODE_DROOP, MODE_CENTRAL = 0, 1, 2


def _clip(x, lo, hi):
    """np.clip without its Python-level overhead (hot loop); same values."""
    return np.minimum(np.maximum(x, lo), hi)


class TurbineArray:
    """n DFIG units integrated together; all arrays have shape (n,)."""

    UNIT_STATE = ("omega_r", "omega_g", "delta", "p_e", "theta", "pitch_int", "omega_ref", "torque_int",
                  "p_avail", "p_deload", "e_mech", "e_elec", "e_damp")   # the per-unit arrays

    @classmethod
    def stacked(cls, arrays) -> "TurbineArray":
        """One array of the units of ``arrays`` (of one make and step), in order, their states
        copied: each unit integrates as it would alone (every operation is per unit)."""
        first = arrays[0]
        if any(a.p != first.p or a.dt != first.dt for a in arrays):
            raise ValueError("stacked arrays must share their DFIG data and step")
        out = copy.copy(first)
        out.n = sum(a.n for a in arrays)
        for name in cls.UNIT_STATE:
            setattr(out, name, np.concatenate([getattr(a, name) for a in arrays]))
        return out

    def __init__(self, params: DfigParams, n: int):
        self.p = params
        self.n = n
        self._build(0.1)  # default control step; set_step() changes it
        z = np.zeros(n)
        self.omega_r, self.omega_g, self.delta = z.copy(), z.copy(), z.copy()
        self.p_e, self.theta, self.pitch_int = z.copy(), z.copy(), z.copy()
        self.omega_ref, self.torque_int = z.copy(), z.copy()   # GE speed controller
        self.p_avail, self.p_deload = z.copy(), z.copy()        # available power, deloaded order
        self._build_avail_table()
        # energy accounting over integrate() calls [pu s]
        self.e_mech = z.copy()
        self.e_elec = z.copy()
        self.e_damp = z.copy()

    def _build(self, dt: float):
        self.dt = dt
        self.n_sub = max(1, int(round(dt / self.p.substep_s)))
        h = dt / self.n_sub
        self.h = h
        phi, gam = shaft_discretisation(self.p, h)
        self._phi, self._gam = phi, gam
        self._k_pe = 1.0 - math.exp(-h / self.p.t_power_s)
        self._k_th = 1.0 - math.exp(-h / self.p.pitch_lag_s)
        self._k_ref = 1.0 - math.exp(-h / self.p.speed_ref_lag_s)
        self._k_avail = 1.0 - math.exp(-dt / self.p.p_avail_filter_s)

    def set_step(self, dt: float):
        if abs(dt - self.dt) > 1e-12:
            self._build(dt)

    # --- initial condition -------------------------------------------------------------
    def _mppt_equilibrium(self, v: np.ndarray):
        """(omega, theta, p_e) of the MPPT equilibrium at wind v (pitching above rated)."""
        p = self.p
        n = v.size
        ge = p.speed_control == "ge"
        w_knee = float(ge_speed_reference(p.speed_ref_knee_p_pu - 1e-12, p)) if ge else p.omega_rated_pu
        # P_m(omega, v, 0) - P_MPPT(omega) is decreasing through the equilibrium; GE: P_MPPT(omega)
        # is the inverse of omega_ref below the knee, omega_rated above
        mppt = _ge_inverse if ge else static_mppt(p)
        omega = bisect_decreasing(lambda w: aero_power_pu(p, w, v, np.zeros(n)) - mppt(w),
                                  np.full(n, 0.52), np.full(n, w_knee))
        if ge:  # the torque loop holds the rated speed once the power reaches the knee
            omega = np.where(aero_power_pu(p, np.full(n, w_knee), v, np.zeros(n))
                             >= p.speed_ref_knee_p_pu, p.omega_rated_pu, omega)
        above = aero_power_pu(p, np.full(n, p.omega_rated_pu), v, np.zeros(n)) > 1.0
        omega = np.where(above, p.omega_rated_pu, omega)
        theta = np.where(above, self._pitch_for(v, np.ones(n)), 0.0)
        if ge:
            pe = np.where(omega >= p.omega_rated_pu, aero_power_pu(p, omega, v, np.zeros(n)), _ge_inverse(omega))
            pe = np.minimum(pe, 1.0)
        else:
            pe = np.minimum(mppt(omega), 1.0)
        return omega, theta, np.where(above, 1.0, pe)

    def _pitch_for(self, v: np.ndarray, p_target: np.ndarray, omega: float | None = None) -> np.ndarray:
        """Pitch angle at which P_m(omega, v, theta) = p_target (0 if none is needed); omega
        defaults to omega_rated."""
        p = self.p
        w = np.full(v.size, p.omega_rated_pu if omega is None else omega)
        theta = bisect_decreasing(lambda th: aero_power_pu(p, w, v, th) - p_target,
                                  np.zeros(v.size), np.full(v.size, p.pitch_max_deg))
        return np.where(aero_power_pu(p, w, v, np.zeros(v.size)) > p_target, theta, 0.0)

    def _build_avail_table(self):
        """P_avail(v) on a wind grid (the estimator's curve): the MPPT steady-state power, or
        with p_avail_estimate cp_max the most P_m(omega, v, 0) over the speed range, at most
        rated (never below the MPPT power, whose speed may lie below omega_min)."""
        p = self.p
        v = np.arange(3.0, 30.0001, 0.05)
        self._avail_v = v
        curve = self._mppt_equilibrium(v)[2]
        if p.p_avail_estimate == "cp_max":
            w = np.linspace(p.omega_min_pu, p.omega_max_pu, 241)[:, None]
            top = np.max(aero_power_pu(p, w, v[None, :], np.zeros((1, v.size))), axis=0)
            curve = np.maximum(curve, np.minimum(top, 1.0))
        self._avail_p = curve

    def available_power(self, v_mps) -> np.ndarray:
        """The available power [pu] at hub wind v, on the p_avail_estimate curve."""
        return np.interp(np.asarray(v_mps, float), self._avail_v, self._avail_p)

    def init_steady_state(self, v_mps: np.ndarray):
        """Put every unit at its equilibrium for wind v: MPPT, or with reserve_pu > 0 the
        deloaded one (over-speed where the rotor can hold (1 - reserve) P_avail below
        omega_max, pitch at omega_max where it cannot)."""
        v = np.broadcast_to(np.asarray(v_mps, float), (self.n,)).copy()
        p = self.p
        omega, theta, pe = self._mppt_equilibrium(v)
        self.p_avail = self.available_power(v)
        self.p_deload = (1.0 - p.reserve_pu) * self.p_avail
        if p.reserve_pu > 0.0:
            # bisection on P_m(omega, v, 0) - P_del over [omega_mppt, omega_max]: P_m > P_del at
            # the MPPT speed and falls on the over-speed side of the cp curve
            target, w_top = self.p_deload, p.omega_max_pu
            w_del = bisect_decreasing(lambda w: aero_power_pu(p, w, v, np.zeros(self.n)) - target,
                                      omega, np.full(self.n, w_top))
            held = aero_power_pu(p, np.full(self.n, w_top), v, np.zeros(self.n)) <= target
            omega = np.where(held, w_del, w_top)
            theta = np.where(held, 0.0, self._pitch_for(v, target, w_top))
            pe = target.copy()
        self.omega_r = omega.copy()
        self.omega_g = omega.copy()
        self.delta = (pe / omega) / p.k_shaft_pu_per_rad  # shaft carries t_e at rest
        self.p_e = pe.copy()
        self.theta = theta.copy()
        # e = 0 at rest; MPPT above rated has P_ord = 1 (no compensation), a deloaded unit has
        # none: the command is the integral
        self.pitch_int = theta.copy()
        self.omega_ref = omega.copy()     # speed error zero, so the torque integral carries t_e
        self.torque_int = pe / omega
        return self

    # --- one control step --------------------------------------------------------------
    def integrate(self, v_mps, mode, p_cmd_pu, dp_droop_pu, p_band_pu=None):
        """Advance one control step dt with sub-steps.

        v_mps: hub wind held over the step. mode: MODE_* per unit. p_cmd_pu: central
        P_ref per unit (used where mode == MODE_CENTRAL). dp_droop_pu: the local frequency
        response offset per unit (droop, LFSM-O; used where mode != MODE_CENTRAL), added to
        the MPPT order or, with a reserve, to the deloaded order (1 - reserve) P_avail.
        p_band_pu: (low, high) per unit that a central order stays within over the step (the
        envelope's rate limit about the last applied order), for an order that follows the
        MPPT order and so moves within the step; a held order needs none.
        Returns (mean electrical power over the step, power order at the end).
        """
        p = self.p
        v = np.asarray(v_mps, float)
        central = mode == MODE_CENTRAL
        droop_off = np.where(central, 0.0, dp_droop_pu)
        deload = p.reserve_pu > 0.0
        # available power: the MPPT steady state at the measured wind, filtered; the deloaded
        # order is its (1 - reserve) share
        self.p_avail = self.p_avail + (self.available_power(v) - self.p_avail) * self._k_avail
        self.p_deload = (1.0 - p.reserve_pu) * self.p_avail
        p_del = self.p_deload
        phi, gam = self._phi, self._gam
        h = self.h
        rate = p.p_rate_pu_per_s * h
        th_rate = p.pitch_rate_deg_per_s * h
        wr, wg, dl = self.omega_r, self.omega_g, self.delta
        pe, th, pint = self.p_e, self.theta, self.pitch_int
        wref, tint = self.omega_ref, self.torque_int
        ge = p.speed_control == "ge"
        cp, mppt_map = cp_function(p), static_mppt(p)
        sched = p.pitch_gain_schedule_deg
        pe_sum = np.zeros(self.n)
        v3 = v * v * v
        # follow_mppt: a central order moves with the unit's own order (MPPT, or the deloaded
        # one) from the value the controller saw at the step's start
        follow = p.central_order == "follow_mppt"
        base0 = (p_del if deload else self.p_mppt()) if follow else 0.0
        for _ in range(self.n_sub):
            lam = p.tip_speed_coeff * wr / v
            pm = p.aero_power_coeff * cp(lam, th) * v3
            if ge:  # GE torque loop: PI on omega_g - omega_ref(P_e), omega_ref lagged
                wref = wref + (ge_speed_reference(pe, p) - wref) * self._k_ref
                err = wg - wref
                tint = _clip(tint + h * p.torque_ki_pu_per_pu_s * err, p.p_min_pu / wg, p.p_max_pu / wg)
                pmppt = _clip(wg * (p.torque_kp_pu_per_pu * err + tint), p.p_min_pu, p.p_max_pu)
            else:
                err = wr - p.omega_rated_pu
                pmppt = mppt_map(wr)
            base = p_del if deload else pmppt
            p_ord = np.where(central, p_cmd_pu + (base - base0) if follow else p_cmd_pu, base + droop_off)
            if p_band_pu is not None:
                p_ord = np.where(central, np.clip(p_ord, p_band_pu[0], p_band_pu[1]), p_ord)
            # below omega_min a unit withdraws its support and orders no more than MPPT, whose
            # order falls with the speed (protects the rotor; a deloaded order would not)
            p_ord = np.where(wr < p.omega_min_pu, np.minimum(p_ord, pmppt), p_ord)
            p_ord = _clip(p_ord, p.p_min_pu, p.p_max_pu)
            # converter: first-order lag with rate limit (eq. 8)
            pe = pe + _clip((p_ord - pe) * self._k_pe, -rate, rate)
            # pitch (Fig. 3): PI on the speed error (GE: omega_g - omega_ref) + PI compensation
            # on P_ord - 1, anti-windup. A deloaded unit's order is below 1 by design: its pitch
            # is a speed limiter at omega_max (it over-speeds up to there), without the compensation.
            if deload:
                err = wg - p.omega_max_pu
                comp = 0.0
            else:
                comp = p_ord - 1.0
            gk = 1.0 / (1.0 + th / sched) if sched > 0.0 else 1.0  # gain scheduling (NREL)
            pint = _clip(pint + h * (gk * p.pitch_ki_deg_per_pu_s * err + p.pitch_kic_deg_per_pu_s * comp),
                           0.0, p.pitch_max_deg)
            th_cmd = _clip(gk * p.pitch_kp_deg_per_pu * err + p.pitch_kpc_deg_per_pu * comp
                             + pint, 0.0, p.pitch_max_deg)
            th = _clip(th + _clip((th_cmd - th) * self._k_th, -th_rate, th_rate),
                         0.0, p.pitch_max_deg)
            # two-mass shaft (eqs. 3-7), exact for the linear part with ZOH torques
            tm = pm / wr
            te = pe / wg
            slip = wr - wg
            self.e_mech += pm * h
            self.e_elec += pe * h
            self.e_damp += p.d_shaft_pu * slip * slip * h
            wr, wg, dl = (phi[0, 0] * wr + phi[0, 1] * wg + phi[0, 2] * dl + gam[0, 0] * tm + gam[0, 1] * te,
                          phi[1, 0] * wr + phi[1, 1] * wg + phi[1, 2] * dl + gam[1, 0] * tm + gam[1, 1] * te,
                          phi[2, 0] * wr + phi[2, 1] * wg + phi[2, 2] * dl + gam[2, 0] * tm + gam[2, 1] * te)
            pe_sum += pe
        self.omega_r, self.omega_g, self.delta = wr, wg, dl
        self.p_e, self.theta, self.pitch_int = pe, th, pint
        self.omega_ref, self.torque_int = wref, tint
        return pe_sum / self.n_sub, p_ord

    def p_mppt(self) -> np.ndarray:
        """The MPPT power order [pu] the speed controller gives now (GE: its torque loop)."""
        p = self.p
        if p.speed_control != "ge":
            return static_mppt(p)(self.omega_r)
        wg = self.omega_g
        return _clip(wg * (p.torque_kp_pu_per_pu * (wg - self.omega_ref) + self.torque_int), p.p_min_pu, p.p_max_pu)

    # --- observation ------------------------------------------------------------------
    def p_mech(self, v_mps):
        return aero_power_pu(self.p, self.omega_r, np.asarray(v_mps, float), self.theta)

    def stored_energy(self):
        """Kinetic + shaft potential energy [pu s] per unit."""
        p = self.p
        return (p.h_turbine_s * self.omega_r ** 2 + p.h_generator_s * self.omega_g ** 2
                + 0.5 * p.k_shaft_pu_per_rad * self.delta ** 2 / p.omega_base_rad_per_s)
