"""Central wind farm MPC (section III.C): allocate the droop response among units, QP by OSQP.

Units i = 1..N (a DFIG group modelled as one unit, or single DFIGs), each with its model (eq. 26;
any kind of wfc_ros.core.models) and rating w_i [MW]; W = sum w_i. Every step, from the measurement (eq. 29):

  min   sum_i sum_t  w_omega (omega_i,t+1 - omega_i,t)^2                     (22)
        + rho_move sum_i sum_j (P_i,j - P_i,j-1)^2                            regularisation
        + rho_dev sum_i sum_t (P_i,t - P_MPPT,i)^2 + slack penalties
  s.t.  z_i,t+1 = A_i z_i,t + B_i [P_i,t, v_i]                               (26), condensed
        sum_i (w_i / W) (P_i,t - P_MPPT,i) = -K_df delta_f   every t          (23)-(25), signed
        p_min <= P_i,t <= p_max, |P_i,t - P_i,t-1| <= rate dt                 (28), rate limits
        omega_min - s_i <= omega_i,t <= omega_max + s_i, s_i >= 0             (27), soft; the
                                               upper side on units that hold a reserve (below)

Assumptions over the horizon (the paper is silent): delta_f, wind v_i and P_MPPT,i are held at
their latest measurements. K_df is per unit of each unit's rating, so the rating-weighted sum
is the same total the farm gives under local droop.

Structure: the states are eliminated (omega is affine in each unit's own P_i; the
free response and the Markov parameters come from A_i, B_i), so each unit has only its
move-blocked inputs P_i (n_blocks values held over blocks of growing length) and one
slack. Units couple only through the n_blocks droop rows. The Hessian is block diagonal
with one dense n_blocks x n_blocks block per unit. Matrix values change only when a model
changes (same sparsity pattern, so OSQP updates in place); vectors change every step. OSQP
is warm-started from the previous solution.

Regularisation: the omega-increment term alone is positive definite in P, but its
eigenvalues scale with (dt / 2H)^2 ~ 1e-4, and units with the same model and nearly the same
state (turbines sharing their group's model) are almost interchangeable. rho_move smooths
P_ref; rho_dev makes the split among such units unique (the equal one) and keeps OSQP's
iterations bounded (docs/mpc.md). The slack has a quadratic and a linear penalty, so the soft
bounds are exact whenever they can be met.

Row scaling: the droop rows enter OSQP as DROOP_ROW_SCALE * w_i / mean(w), not w_i / W (the
same equality): entries of 1/150 make the multipliers large and OSQP slow once rate limits are
active (test_mpc.py bounds the iterations on the 150-turbine case).

Over-speed: the models have no pitch, so above rated wind their free response climbs past
omega_max while the plant's speed controller holds the rotor at rated speed (docs/results.md).
Bounding such predictions makes the QP raise P to slow rotors that pitch already holds, and
OSQP slow. A deloaded unit instead runs up to
omega_max and pitches there, and the bound tells the QP that its rotor cannot store more.
So the upper side of (27) is taken on units that hold a reserve (omega_upper_bound).

The cost is one object (Objective): the Hessian's values, each step's linear term and the split
reported at the solution come from it. The controller resolves its bound modes into a
StepBounds (FarmMpc.bounds) before each step; step() takes the arrays.

Step cost: the omega rows hold only the blocks that act before their check point (causal), and
the step's vectors come from per-model maps (E^T D F_z, E^T D f_v, ...) computed in set_model, so
a step never forms the (N, T) free response.

When the P bounds (with rate limits) cannot deliver the requirement, the requirement is
saturated at the nearest achievable total for that block and ``saturated`` is set. The
equality then holds for the saturated total, and the droop tracking error reports the
shortfall.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp

from wfc_ros.core.models import MeasurementHistory
from wfc_ros.core.params import Param

MPC_PARAMS = (
    Param("horizon_steps", 100, "steps", "prediction horizon T (10 s at 0.1 s)", "paper IV.A", lo=2, hi=1000),
    Param("block_lengths", [1, 1, 1, 1, 2, 2, 4, 8, 16, 32, 32], "steps",
          "move blocking: P_ref is held over blocks of these lengths (sum = horizon_steps)", "our choice", lo=1),
    Param("weight_omega", 1e4, "1/pu^2", "weight of squared rotor-speed increments (22)", "our scaling", lo=0.0, lo_open=True),
    Param("rho_move", 1e-2, "1/pu^2", "regularisation on P_ref moves (strict convexity, conditioning)", "our choice", lo=0.0),
    Param("rho_dev", 3.0, "1/(pu^2 step)", "regularisation on P_ref - P_MPPT per step: a unique split among units the models cannot tell apart", "development seeds 2-6 (bench/select_rho_dev.py, docs/results.md): 3 ties with 1 on gamma and polishes every 150-turbine step (bench/qp_conditioning.py)", lo=0.0),
    Param("rho_dev_reserve", 30.0, "1/(pu^2 step)", "rho_dev of a unit that holds a reserve (its P_ref - deloaded order)", "development seeds 2-6 of the damped grid with a 10 % reserve (bench/select_rho_dev.py, docs/results.md): the lowest mean gamma of 1, 3, 10, 30, 100; 3 gives 25 % more", lo=0.0),
    Param("rho_baseline", 0.0, "1/pu", "weight of the farm's predicted loss of its own MPPT orders: each unit's slope of P_MPPT in omega (estimated from its measurements) times its predicted speed change, rating-weighted, summed over the horizon (0: the paper's cost)", "experiments/baseline_pricing", lo=0.0, research="experiments/baseline_pricing"),
    Param("slack_quadratic", 1e4, "1/pu^2", "quadratic penalty of the rotor-speed bound slack", "our choice", lo=0.0),
    Param("slack_linear", 1e2, "1/pu", "linear penalty of the rotor-speed bound slack", "our choice", lo=0.0),
    Param("omega_upper_bound", "deloaded_units", "", "where the QP bounds over-speed (the upper side of eq. 27): deloaded_units (units that hold a reserve, whose speed controller runs them up to omega_max and pitches there), all_units (eq. 27 as printed), none. A unit at MPPT is held at rated speed by its own speed controller and pitch, below omega_max", "paper eq. 27; GE 2003 (sim_nodes/dfig.py). The models have no pitch: above rated wind they predict over-speeds the plant does not reach, and bounding those made OSQP slow (150 turbines); with a reserve the bound lowered gamma on development seeds 2-6 (docs/mpc.md)", choices=("deloaded_units", "all_units", "none"), research="experiments/omega_upper_bound"),
    Param("solver_eps", 1e-3, "", "OSQP eps_abs and eps_rel; solutions are then polished (exact active set)", "our choice: on the 30 s load step the polished solutions equal an eps 1e-9 solve within 1e-8 pu, with 3 groups and 150 turbines (docs/mpc.md)", lo=1e-12, hi=1e-2),
    Param("solver_max_iter", 4000, "", "OSQP iteration limit", "our choice", lo=10),
    Param("time_budget_s", 0.05, "s", "solver time limit; beyond it the step falls back to droop", "half the 0.1 s control period", lo=0.001, hi=1.0),
)

OK_STATUSES = ("solved", "solved inaccurate")
REFINE_EPS_FACTOR = 0.01  # an unpolished solution is refined once at solver_eps * this
DROOP_ROW_SCALE = 30.0  # droop rows (23)-(25) enter OSQP as DROOP_ROW_SCALE * w_i / mean(w)


def droop_allocation(p_mppt, delta_f_hz, kdf_pu_per_hz, p_min, p_max):
    """Fallback: every unit gives -K_df delta_f on its own rating (what local droop asks),
    clipped to its P bounds."""
    return np.clip(np.asarray(p_mppt, float) - kdf_pu_per_hz * delta_f_hz, p_min, p_max)


def available_power_order_allocation(p_base, p_avail, delta_f_hz, kdf_pu_per_hz, w, p_min, p_max):
    """Central baseline (the paper's ref. [11]): the farm's requirement -K_df delta_f sum(w),
    given unit by unit in the order of their available power (in MW, the most first), each up to
    its headroom (p_max - its baseline; down to p_min over-frequency); p_avail NaN: the baseline
    orders them. What the headroom cannot deliver is not asked of anyone."""
    base = np.asarray(p_base, float)
    w = np.asarray(w, float)
    lo, hi = np.broadcast_to(p_min, base.shape), np.broadcast_to(p_max, base.shape)
    pa = np.asarray(p_avail, float)
    avail = np.where(np.isfinite(pa), pa, base) * w
    need = -kdf_pu_per_hz * delta_f_hz * float(w.sum())      # MW (w in MW)
    p = np.clip(base, lo, hi)
    for i in np.argsort(-avail, kind="stable"):
        if abs(need) <= 1e-12:
            break
        room = (hi[i] - p[i]) * w[i] if need > 0 else (lo[i] - p[i]) * w[i]   # signed, MW
        take = min(need, room) if need > 0 else max(need, room)
        p[i] += take / w[i]
        need -= take
    return p


@dataclass
class MpcResult:
    p_ref_pu: np.ndarray
    status: str
    iterations: int
    solve_s: float
    objective: float
    tracking_error_pu: float    # sum_i (w_i/W)(P_i - P_MPPT,i) + K_df delta_f, at the first step
    fallback: str               # "" when the QP solution is used
    saturated: bool
    polished: bool = False      # OSQP's solution polishing succeeded (exact active set)
    unmodelled: tuple = ()      # units without a model, on their local droop share
    _prediction: tuple | None = field(default=None, repr=False)  # (Fz, fv, GM, z0, v, P) when solved
    _costs: tuple | None = field(default=None, repr=False)       # (objective, omega0, p_prev, p_mppt, slack)

    @property
    def predicted_omega_pu(self) -> np.ndarray | None:
        """(N, T) predicted rotor speeds when solved; computed on demand, off the control step."""
        if self._prediction is None:
            return None
        Fz, fv, GM, z0, v, P = self._prediction
        return np.einsum("ntk,nk->nt", Fz, z0) + fv * v[:, None] + np.einsum("itb,ib->it", GM, P)

    @property
    def cost_terms(self) -> dict:
        """The objective's parts at the solution: eq. (22) (rotor-speed increments), rho_move,
        rho_dev and the slack penalties; NaN when not solved. Computed on demand, off the step."""
        if self._prediction is None or self._costs is None:
            return {k: float("nan") for k in Objective.TERMS}
        objective, omega0, pp, pm, slack, bw = self._costs
        return objective.split(omega0, self.predicted_omega_pu, pp, self._prediction[5], pm, slack, bw)


class Objective:
    """The QP's cost, written once: eq. (22) (squared rotor-speed increments, weight_omega), the
    regularisation (rho_move on P_ref moves, rho_dev per unit on P_ref - P_MPPT per step) and
    the slack penalties. The Hessian values (set_model), each step's linear term (step) and the
    split reported at the solution (MpcResult.cost_terms) all come from here. P is the
    move-blocked input (n_blocks values per unit, block j held block_len[j] steps)."""
    TERMS = ("omega", "move", "dev", "slack")

    def __init__(self, values: dict, block_len: np.ndarray, rho_dev_pu: np.ndarray):
        self.w_omega, self.rho_move = float(values["weight_omega"]), float(values["rho_move"])
        self.slack_q, self.slack_l = float(values["slack_quadratic"]), float(values["slack_linear"])
        self.rho_baseline = float(values.get("rho_baseline", 0.0))
        self.block_len, self.rho_dev = block_len, np.asarray(rho_dev_pu, float)
        nb = len(block_len)
        Db = np.eye(nb) - np.eye(nb, k=-1)
        self._moves = Db.T @ Db
        self._reg = {}      # rho_dev -> the regularisation's Hessian block

    def hessian(self, E: np.ndarray, unit: int) -> np.ndarray:
        """A unit's (n_blocks x n_blocks) Hessian block; E maps its P to its omega increments."""
        rho = float(self.rho_dev[unit])
        if rho not in self._reg:
            self._reg[rho] = self.rho_move * self._moves + rho * np.diag(self.block_len)
        return 2.0 * (self.w_omega * (E.T @ E) + self._reg[rho])

    def slack_hessian(self, n: int) -> np.ndarray:
        return np.full(n, 2.0 * self.slack_q)

    def linear(self, Etd: np.ndarray, p_prev: np.ndarray, p_mppt: np.ndarray, baseline=None) -> np.ndarray:
        """The step's linear term q: E^T d (Etd, (units, blocks)) of eq. (22)'s increments from
        the free response, the first move from the last P_ref, the deviation from P_MPPT, the
        baseline loss (baseline: (weights, GM) of baseline_weights, or None); then the slacks'
        linear penalty."""
        qP = 2.0 * self.w_omega * Etd
        qP[:, 0] -= 2.0 * self.rho_move * p_prev
        qP -= 2.0 * self.rho_dev[:, None] * self.block_len[None, :] * p_mppt[:, None]
        if baseline is not None:
            bw, GM = baseline
            qP -= bw[:, None] * GM.sum(axis=1)
        return np.concatenate([qP.ravel(), np.full(len(p_prev), self.slack_l)])

    def baseline_weights(self, wn: np.ndarray, slope: np.ndarray) -> np.ndarray:
        """Each unit's weight in the baseline term, rho_baseline w_i / W dP_MPPT,i / domega: the
        term is - sum_i weight_i sum_t (omega_i,t - omega_i,0), the rating-weighted MPPT orders
        the predicted speeds would take from the farm."""
        return self.rho_baseline * wn * slope

    def split(self, omega0, omega_pred, p_prev, P, p_mppt, slack, baseline_w=None) -> dict:
        """Each term's value at a solution (omega_pred (units, T), P (units, blocks))."""
        inc = np.diff(np.column_stack([omega0, omega_pred]), axis=1)
        moves = np.diff(np.column_stack([p_prev, P]), axis=1)
        out = {"omega": float(self.w_omega * np.sum(inc * inc)),
               "move": float(self.rho_move * np.sum(moves * moves)),
               "dev": float(np.sum(self.rho_dev[:, None] * self.block_len[None, :] * (P - p_mppt[:, None]) ** 2)),
               "slack": float(self.slack_q * np.sum(slack * slack) + self.slack_l * np.sum(slack))}
        if baseline_w is not None:
            out["baseline"] = float(-np.sum(baseline_w[:, None] * (omega_pred - np.asarray(omega0)[:, None])))
        return out


class MpptSlope:
    """Each unit's slope of its own MPPT order in its rotor speed, dP_MPPT/domega [pu/pu], from
    the measurements alone: an exponentially weighted regression of P_MPPT on omega over about
    WINDOW_STEPS steps, clipped to [0, MAX]; 0 while the speed has not moved enough
    to tell (a unit that pitch holds at rated speed, whose order does not follow it)."""
    WINDOW_STEPS = 600            # 60 s at 0.1 s
    MAX = 5.0                     # pu/pu: the GE and NREL 5 MW MPPT curves are about 1.3-1.6
    MIN_OMEGA_VAR = 1e-6          # pu^2: (1e-3 pu)^2

    def __init__(self, n: int):
        self.a = 1.0 / self.WINDOW_STEPS
        self.mean_w = self.mean_p = None
        self.var_w = np.zeros(n)
        self.cov_wp = np.zeros(n)

    def update(self, omega_pu, p_mppt_pu) -> np.ndarray:
        w, p = np.asarray(omega_pu, float), np.asarray(p_mppt_pu, float)
        if self.mean_w is None:
            self.mean_w, self.mean_p = w.copy(), p.copy()
        else:
            dw, dp, a = w - self.mean_w, p - self.mean_p, self.a
            self.mean_w += a * dw
            self.mean_p += a * dp
            self.var_w = (1.0 - a) * (self.var_w + a * dw * dw)
            self.cov_wp = (1.0 - a) * (self.cov_wp + a * dw * dp)
        ok = self.var_w > self.MIN_OMEGA_VAR
        slope = np.divide(self.cov_wp, self.var_w, out=np.zeros_like(self.var_w), where=ok)
        return np.clip(slope, 0.0, self.MAX)


class StepBounds(NamedTuple):
    """One step's bounds per unit (FarmMpc.bounds resolves the controller's modes into them)."""
    p_hi_pu: np.ndarray      # upper P_ref bound: p_max, or lower where a unit's headroom ends
    p_short_pu: np.ndarray   # the upper bound of a block whose requirement p_hi_pu cannot deliver
                             # (p_hi_pu itself, or p_max: the kinetic energy beyond the reserve)
    omega_hi: np.ndarray     # bool: units whose predicted speed is kept below omega_max (eq. 27)
    omega_lo: np.ndarray | None = None   # bool: units whose predicted speed is kept above omega_min
                                         # (eq. 27; None: every unit)


class _UnitMaps(NamedTuple):
    """One model's condensed matrices (set_model), shared by every unit that follows it."""
    Fz: np.ndarray    # (T, nz) free response from the lifted state
    fv: np.ndarray    # (T,) free response from the wind
    GM: np.ndarray    # (T, nb) omega from the move-blocked P (Markov parameters)
    E: np.ndarray     # (T, nb) omega increments from P
    Kz: np.ndarray    # (nb, nz) E^T D Fz: the step's objective vector is linear in z0, v, omega_0
    kv: np.ndarray    # (nb,) E^T D fv
    k0: np.ndarray    # (nb,) E^T e_0 (the increment from the measured omega_0)
    Fc: np.ndarray    # (nc, nz) Fz at the omega check points
    fvc: np.ndarray   # (nc,)


STEP_MAPS = ("Fz", "fv", "GM", "Kz", "kv", "k0", "Fc", "fvc")  # stacked over units for the step


class _Stacks(NamedTuple):
    """The _UnitMaps of every unit stacked (padded to the largest state nz), and the units
    grouped by how their state is computed: [(model class, models, unit indices)]."""
    Fz: np.ndarray
    fv: np.ndarray
    GM: np.ndarray
    Kz: np.ndarray
    kv: np.ndarray
    k0: np.ndarray
    Fc: np.ndarray
    fvc: np.ndarray
    state_groups: list
    nz: int
    pinned: np.ndarray | None    # bool per unit: no model (its local droop share); None: every unit has one


class _Pattern:
    """A fixed sparsity pattern: triplets in our order -> CSC with a stable data permutation."""

    def __init__(self, rows, cols, shape):
        rows, cols = np.asarray(rows), np.asarray(cols)
        tag = sp.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)), shape=shape)
        tag.sort_indices()
        self.perm = tag.data.astype(np.int64) - 1
        self.indices, self.indptr, self.shape = tag.indices.copy(), tag.indptr.copy(), shape

    def matrix(self, vals):
        return sp.csc_matrix((np.asarray(vals, float)[self.perm], self.indices, self.indptr), shape=self.shape)

    def data(self, vals):
        return np.asarray(vals, float)[self.perm]


class FarmMpc:
    def __init__(self, weights_mw, p_min_pu, p_max_pu, omega_min_pu, omega_max_pu, rate_pu_per_step,
                 values: dict, dt_s: float = 0.1, rho_dev_pu=None):
        """rho_dev_pu: each unit's rho_dev (default values['rho_dev'] for all)."""
        self.w = np.asarray(weights_mw, float)
        self.n = n = len(self.w)
        self.wn = self.w / self.w.sum()
        self.eq_scale = DROOP_ROW_SCALE * n   # row scaling only: the same equality (docs/mpc.md: conditioning)
        bc = lambda x: np.broadcast_to(np.asarray(x, float), (n,)).copy()  # noqa: E731
        self.p_min, self.p_max = bc(p_min_pu), bc(p_max_pu)
        self.om_min, self.om_max = bc(omega_min_pu), bc(omega_max_pu)
        self.rate = bc(rate_pu_per_step)
        self.v = dict(values)
        self.dt_s = dt_s
        self.T = T = int(values["horizon_steps"])
        blocks = [int(b) for b in values["block_lengths"]]
        if sum(blocks) != T:
            raise ValueError(f"block_lengths sum to {sum(blocks)}, horizon_steps is {T}")
        self.nb = nb = len(blocks)
        self.block_len = np.asarray(blocks, float)
        self.block_of = np.repeat(np.arange(nb), blocks)            # step -> block
        self.check = np.cumsum(blocks) - 1                           # omega checked at block ends
        self.M = np.zeros((T, nb))
        self.M[np.arange(T), self.block_of] = 1.0
        D = np.eye(T) - np.eye(T, k=-1)                              # increments of omega_1..T
        self.D = D
        self.objective = Objective(values, self.block_len,
                                   bc(values["rho_dev"] if rho_dev_pu is None else rho_dev_pu))
        self.models: list = [None] * n     # each unit's model (a kind of wfc_ros.core.models)
        self._unit_mats: list[_UnitMaps | None] = [None] * n
        self._prob = None
        self._dirty = True
        self._stacks = None
        self.history = MeasurementHistory()   # the units' latest samples, which their states come from
        self.mppt_slope = MpptSlope(n)        # each unit's dP_MPPT/domega, for rho_baseline
        self._depth = 0                       # samples of it the models' states need
        self._polished = False
        nc = len(self.check)
        self._no_maps = _UnitMaps(np.zeros((T, 1)), np.zeros(T), np.zeros((T, nb)), np.zeros((T, nb)),
                                  np.zeros((nb, 1)), np.zeros(nb), np.zeros(nb), np.zeros((nc, 1)), np.zeros(nc))
        self._build_patterns()

    # -- model handling ------------------------------------------------------------------
    def set_model(self, units, model) -> None:
        """Unit ``units`` (an index, or a sequence of indices sharing the model) now follows ``model``."""
        A, B = model.A, model.B
        T = self.T
        Fz = np.empty((T, A.shape[0]))
        fv = np.empty(T)
        h = np.empty(T)
        Ak = np.eye(A.shape[0])
        acc_v = np.zeros(A.shape[0])
        for t in range(T):
            # omega_t+1 = [A^(t+1) z0]_0 + sum_s [A^(t-s) B_v]_0 v + sum_s [A^(t-s) B_p]_0 P_s
            h[t] = (Ak @ B[:, 0])[0]
            acc_v = A @ acc_v + B[:, 1]
            Ak = A @ Ak
            Fz[t] = Ak[0]
            fv[t] = acc_v[0]
        H = np.zeros((T, T))
        for t in range(T):
            H[t, :t + 1] = h[t::-1]
        GM = H @ self.M
        E = self.D @ GM
        # E^T d with d = D (Fz z0 + fv v) - e_0 omega_0: the increments the objective (22) sees
        mats = _UnitMaps(Fz, fv, GM, E, E.T @ (self.D @ Fz), E.T @ (self.D @ fv), E[0].copy(),
                         Fz[self.check], fv[self.check])
        for i in np.atleast_1d(units):
            self._unit_mats[int(i)] = mats
            self.models[int(i)] = model
        self._depth = max(m.history_steps for m in self.models if m is not None)
        self._dirty = True
        self._stacks = None

    def set_time_budget(self, time_budget_s: float) -> None:
        """Solver time limit (and fallback threshold) from the next step."""
        self.v["time_budget_s"] = float(time_budget_s)
        if self._prob is not None:
            self._prob.update_settings(time_limit=self.v["time_budget_s"])

    @property
    def ready(self) -> bool:
        """Every unit has a model."""
        return all(m is not None for m in self.models)

    @property
    def any_model(self) -> bool:
        """The QP runs once one unit has a model; a unit without one gets its local droop share."""
        return any(m is not None for m in self.models)

    def _maps(self, i: int) -> "_UnitMaps":
        """Unit i's condensed maps; a unit without a model has none (zeros: its P is held)."""
        return self._unit_mats[i] if self._unit_mats[i] is not None else self._no_maps

    def clear_model(self, units) -> None:
        """Units ``units`` have no usable model from the next step: their local droop share."""
        for i in np.atleast_1d(units):
            self._unit_mats[int(i)] = None
            self.models[int(i)] = None
        self._depth = max((m.history_steps for m in self.models if m is not None), default=0)
        self._dirty = True
        self._stacks = None

    # -- QP structure --------------------------------------------------------------------
    def _build_patterns(self):
        n, nb, nc = self.n, self.nb, len(self.check)
        nx = n * nb + n
        self.nx = nx
        iu = np.triu_indices(nb)
        pr, pc = [], []
        for i in range(n):
            pr.append(i * nb + iu[0])
            pc.append(i * nb + iu[1])
        pr.append(n * nb + np.arange(n))
        pc.append(n * nb + np.arange(n))
        self._iu = iu
        self.P_pat = _Pattern(np.concatenate(pr), np.concatenate(pc), (nx, nx))
        rows, cols = [], []
        r = 0
        # droop rows: one per block
        for j in range(nb):
            rows.append(np.full(n, r + j))
            cols.append(np.arange(n) * nb + j)
        r += nb
        self.row_eq = (0, nb)
        # P bounds
        rows.append(r + np.arange(n * nb))
        cols.append(np.arange(n * nb))
        self.row_bound = (r, r + n * nb)
        r += n * nb
        # rate: first block vs previous P_ref, then block to block
        for i in range(n):
            rows.append(np.array([r + i * nb]))
            cols.append(np.array([i * nb]))
            for j in range(1, nb):
                rows.append(np.array([r + i * nb + j] * 2))
                cols.append(np.array([i * nb + j, i * nb + j - 1]))
        self.row_rate = (r, r + n * nb)
        r += n * nb
        # omega soft bounds: lower rows (+s), upper rows (-s), per unit and check point; the
        # omega checked after block c depends on blocks 0..c only (causal), no structural zeros
        self.dep = self.block_of[self.check] + 1
        for i in range(n):
            for side in range(2):
                for c in range(nc):
                    rows.append(np.full(self.dep[c] + 1, r))
                    cols.append(np.concatenate([i * nb + np.arange(self.dep[c]), [n * nb + i]]))
                    r += 1
        self.row_omega = (self.row_rate[1], r)
        rows.append(r + np.arange(n))
        cols.append(n * nb + np.arange(n))
        r += n
        self.m = r
        self.A_pat = _Pattern(np.concatenate(rows), np.concatenate(cols), (r, nx))

    def _matrix_values(self):
        n, nb, nc = self.n, self.nb, len(self.check)
        pv = [self.objective.hessian(self._maps(i).E, i)[self._iu] for i in range(n)]
        pv.append(self.objective.slack_hessian(n))
        av = [np.tile(self.wn * self.eq_scale, nb), np.ones(n * nb)]
        rate_vals = np.concatenate([[1.0]] + [[1.0, -1.0]] * (nb - 1))
        av.append(np.tile(rate_vals, n))
        for i in range(n):
            GMc = self._maps(i).GM[self.check]
            for sgn in (1.0, -1.0):
                av += [np.append(GMc[c, :self.dep[c]], sgn) for c in range(nc)]
        av.append(np.ones(n))
        return np.concatenate(pv), np.concatenate(av)

    def prepare(self) -> None:
        """Set the solver up (factorise) now, outside the control loop, once a model is in."""
        if self._prob is not None or not self.any_model:
            return
        pv, av = self._matrix_values()
        lo, hi = np.full(self.m, -np.inf), np.full(self.m, np.inf)
        v = self.v
        self._prob = osqp.OSQP()
        self._prob.setup(self.P_pat.matrix(pv), np.zeros(self.nx), self.A_pat.matrix(av), lo, hi,
                         eps_abs=v["solver_eps"], eps_rel=v["solver_eps"],
                         max_iter=int(v["solver_max_iter"]), polishing=True, warm_starting=True,
                         check_termination=5,  # stop at the first converged multiple of 5 (default 25)
                         verbose=False, time_limit=v["time_budget_s"])
        self._dirty = False

    def refresh(self) -> None:
        """Push changed model matrices into the solver now (refactorise outside a step)."""
        if self._prob is None:
            self.prepare()
        elif self._dirty:
            pv, av = self._matrix_values()
            self._prob.update(Px=self.P_pat.data(pv), Ax=self.A_pat.data(av))
            self._dirty = False
        if self.any_model:
            self._stacked()

    # -- one control step ----------------------------------------------------------------
    def bounds(self, p_hi_pu=None, beyond_reserve: bool = False,
               omega_upper_bound: str = "deloaded_units", p_cap_pu=None) -> StepBounds:
        """A step's bounds from the controller's modes. p_hi_pu: per-unit upper bounds (the
        available power of units that hold a reserve; inf or None: p_max), kept within [p_min,
        p_max]. beyond_reserve: a block whose requirement p_hi_pu cannot deliver is bounded by
        p_max instead (the rotors' kinetic energy beyond the reserve, as local droop draws it;
        eq. (27) guards omega_min). omega_upper_bound: where the upper side of eq. (27) holds:
        deloaded_units (a finite p_hi_pu), all_units, none. p_cap_pu: a further cap on both upper
        bounds per unit (the controller's under-speed headroom; inf or None: none); a capped unit
        has no lower side of eq. (27): the cap keeps it from being asked support near omega_min."""
        if p_hi_pu is None:
            p_hi, held = self.p_max, np.zeros(self.n, bool)
        else:
            hi = np.asarray(p_hi_pu, float)
            held = np.isfinite(hi)
            p_hi = np.maximum(np.minimum(self.p_max, np.where(held, hi, self.p_max)), self.p_min)
        omega_hi = {"all_units": np.ones(self.n, bool), "none": np.zeros(self.n, bool)}.get(omega_upper_bound, held)
        p_short = self.p_max if beyond_reserve else p_hi
        omega_lo = None
        if p_cap_pu is not None:    # a capped unit's omega_min is the cap's business, not eq. (27)'s
            cap = np.maximum(np.asarray(p_cap_pu, float), self.p_min)
            p_hi, p_short = np.minimum(p_hi, cap), np.minimum(p_short, cap)
            omega_lo = ~np.isfinite(np.asarray(p_cap_pu, float))
        return StepBounds(p_hi, p_short, omega_hi, omega_lo)

    def step(self, omega_pu, v_mps, p_mppt_pu, p_prev_pu, delta_f_hz, kdf_pu_per_hz,
             bounds: StepBounds | None = None) -> MpcResult:
        """One QP step. p_mppt_pu: each unit's baseline (P_MPPT, or its deloaded order); the
        droop requirement is taken on it. bounds: this step's (FarmMpc.bounds; default p_max and
        no over-speed bound). ``saturated`` says that the bounds with the rate limits could not
        deliver the first block's requirement (with p_short_pu above p_hi_pu: the reserve ran out)."""
        omega, vv, pm, pp = (np.asarray(a, float) for a in (omega_pu, v_mps, p_mppt_pu, p_prev_pu))
        t0 = time.perf_counter()
        bounds = bounds or self.bounds()
        fb = (pm, delta_f_hz, kdf_pu_per_hz, t0, bounds.p_short_pu)   # the fallback: local droop's bounds
        if not self.any_model:
            return self._fallback(*fb, f"no model for unit(s) {list(range(self.n))}")
        bad = ~(np.isfinite(omega) & np.isfinite(vv) & np.isfinite(pm) & np.isfinite(pp)) | (vv <= 0)
        if bad.any() or not math.isfinite(delta_f_hz):
            return self._fallback(*fb, "non-finite or invalid measurement")
        pp = np.clip(pp, self.p_min, self.p_max)
        st = self._stacked()
        self.observe(omega, vv, pp)
        z0 = self._initial_state(st)
        # objective vector from the free response (eq. 29 lift, then eq. 26), through the
        # per-model maps of set_model (the (N, T) free response itself is not needed)
        Etd = np.einsum("nbk,nk->nb", st.Kz, z0) + st.kv * vv[:, None] - st.k0 * omega[:, None]
        bw = None   # the research term's weights (rho_baseline); the paper's cost has none
        if self.objective.rho_baseline > 0.0:
            bw = self.objective.baseline_weights(self.wn, self.mppt_slope.update(omega, pm))
        q = self.objective.linear(Etd, pp, pm, None if bw is None else (bw, st.GM))
        lo, hi, req_b, lo_b0, hi_b0, saturated = self._constraint_bounds(st, z0, vv, pm, pp, delta_f_hz,
                                                                        kdf_pu_per_hz, bounds)
        self.refresh()  # set up, or new model matrices, if needed
        self._prob.update(q=q, l=lo, u=hi)
        status, x, iters, obj = self._solve()
        if status not in OK_STATUSES or x is None or not np.all(np.isfinite(x)):
            return self._fallback(*fb, f"solver: {status}", status, iters)
        n, nb = self.n, self.nb
        P = x[:n * nb].reshape(n, nb)
        p0 = self._enforce_first_step(P[:, 0].copy(), req_b, lo_b0, hi_b0, st.pinned)
        elapsed = time.perf_counter() - t0
        if elapsed > self.v["time_budget_s"]:
            return self._fallback(*fb, f"time budget exceeded ({elapsed * 1e3:.1f} ms)", status, iters)
        err = float(self.wn @ (p0 - pm) + kdf_pu_per_hz * delta_f_hz)
        return MpcResult(p0, status, iters, elapsed, obj, err, "", saturated, polished=self._polished,
                         unmodelled=tuple(np.flatnonzero(st.pinned).tolist()) if st.pinned is not None else (),
                         _prediction=(st.Fz, st.fv, st.GM, z0, vv, P.copy()),
                         _costs=(self.objective, omega, pp, pm, x[n * nb:].copy(), bw))

    def _constraint_bounds(self, st, z0, vv, pm, pp, delta_f_hz, kdf, bounds: StepBounds):
        """The step's l and u: the droop requirement per block, saturated at what the bounds and
        rate limits allow (a saturated block pinned through its bounds), the P bounds, the rate
        limits and the rotor-speed rows; also the first block's requirement and upper bound, and
        ``saturated``."""
        nb = self.nb
        req = float(self.wn @ pm) - kdf * delta_f_hz
        steps = np.arange(1, nb + 1)[:, None]
        lo_b = np.maximum(self.p_min, pp - self.rate * steps)       # (nb, N)

        # (nb, N) under a cap: the most each block reaches at its rate limit, and its P bound; a
        # unit above a fallen cap comes down as fast as its rate limit allows
        def capped(top):
            return np.maximum(np.minimum(top, pp + self.rate * steps), lo_b), np.maximum(top, lo_b)
        hi_b, bhi = capped(bounds.p_hi_pu)
        pinned = st.pinned
        if pinned is not None:   # a unit without a model: its local droop share, held in every block
            share = np.clip(pm - kdf * delta_f_hz, self.p_min, bounds.p_short_pu)
            pin = np.clip(share[None, :], lo_b, pp + self.rate * steps)
            lo_b, hi_b, bhi = (np.where(pinned, pin, x) for x in (lo_b, hi_b, bhi))
        beyond = bool(np.any(bounds.p_short_pu > bounds.p_hi_pu))
        short = req > hi_b @ self.wn + 1e-12               # blocks the headroom cannot deliver
        if beyond and short.any():
            top, btop = capped(bounds.p_short_pu)
            if pinned is not None:
                top, btop = np.where(pinned, hi_b, top), np.where(pinned, bhi, btop)
            hi_b[short], bhi[short] = top[short], btop[short]
        req_b = np.clip(req, lo_b @ self.wn, hi_b @ self.wn)
        saturated = bool(abs(req_b[0] - req) > 1e-12) or (beyond and bool(short[0]))
        lo = np.empty(self.m)
        hi = np.empty(self.m)
        lo[:nb] = hi[:nb] = req_b * self.eq_scale
        a, b = self.row_bound
        blo = np.tile(self.p_min, (nb, 1)) if pinned is None else np.where(pinned, lo_b, self.p_min)
        # a saturated block has a single feasible point (every unit at its limit): pin it
        # through the bounds and free its droop row, instead of a degenerate equality
        sat_hi = req > hi_b @ self.wn - 1e-12
        sat_lo = req < lo_b @ self.wn + 1e-12
        blo[sat_hi] = bhi[sat_hi] = hi_b[sat_hi]
        blo[sat_lo] = bhi[sat_lo] = lo_b[sat_lo]
        sat = sat_hi | sat_lo
        lo[:nb][sat], hi[:nb][sat] = -np.inf, np.inf
        lo[a:b] = blo.T.ravel()
        hi[a:b] = bhi.T.ravel()
        a, b = self.row_rate
        ref = np.zeros(self.n * nb)  # block 0 moves from the last P_ref, later blocks from the previous block
        ref[::nb] = pp
        r = np.repeat(self.rate, nb)
        lo[a:b] = ref - r
        hi[a:b] = ref + r
        a, b = self.row_omega
        nc = len(self.check)
        fc = np.einsum("nck,nk->nc", st.Fc, z0) + st.fvc * vv[:, None]     # free response at the checks (N, nc)
        om = np.empty((self.n, 2, nc, 2))
        om[:, 0, :, 0] = (self.om_min[:, None] - fc)
        if bounds.omega_lo is not None:
            om[~bounds.omega_lo, 0, :, 0] = -np.inf
        om[:, 0, :, 1] = np.inf
        om[:, 1, :, 0] = -np.inf
        om[:, 1, :, 1] = np.where(bounds.omega_hi[:, None], self.om_max[:, None] - fc, np.inf)
        if pinned is not None:   # no model: no prediction to bound
            om[pinned, 0, :, 0], om[pinned, 1, :, 1] = -np.inf, np.inf
        lo[a:b] = om[..., 0].ravel()
        hi[a:b] = om[..., 1].ravel()
        lo[b:] = 0.0
        hi[b:] = np.inf
        return lo, hi, req_b[0], lo_b[0], hi_b[0], saturated

    def _solve(self):
        """OSQP from the warm start; a solution whose polishing missed the active set goes on
        from its iterate at a tighter eps and is polished again, so that the answer is exact,
        not one that depends on the warm start. (status, x, iterations, objective)."""
        res = self._prob.solve(raise_error=False)
        info = res.info
        iters = int(info.iter)
        if str(info.status) in OK_STATUSES and int(info.status_polish) != 1:
            eps = self.v["solver_eps"] * REFINE_EPS_FACTOR
            self._prob.update_settings(eps_abs=eps, eps_rel=eps)
            res = self._prob.solve(raise_error=False)
            self._prob.update_settings(eps_abs=self.v["solver_eps"], eps_rel=self.v["solver_eps"])
            info = res.info
            iters += int(info.iter)
        self._polished = int(info.status_polish) == 1
        return str(info.status), res.x, iters, float(info.obj_val)

    def _stacked(self) -> _Stacks:
        """Per-unit matrices stacked over units (rebuilt when a model changes). Models of other
        state sizes (an ARX's delay state) are padded with zero columns to the largest."""
        if self._stacks is None:
            um = [self._maps(i) for i in range(self.n)]
            nz = max(u.Fz.shape[1] for u in um)
            pad = lambda x: np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, nz - x.shape[-1])])  # noqa: E731
            groups: dict = {}
            for i, m in enumerate(self.models):
                if m is not None:
                    groups.setdefault((type(m), m.state_key), []).append(i)
            state_groups = [(cls, [self.models[i] for i in ix], np.array(ix, int)) for (cls, _), ix in groups.items()]
            self._stacks = _Stacks(*(np.stack([pad(getattr(u, f)) if f in ("Fz", "Kz", "Fc") else getattr(u, f)
                                               for u in um]) for f in STEP_MAPS),
                                   state_groups, nz, None if self.ready else np.array([m is None for m in self.models]))
        return self._stacks

    def observe(self, omega_pu, v_mps, p_prev_pu) -> None:
        """One step's measurement into the units' history: omega, wind and the P_ref applied
        before this step. step() calls it; a step that allocates without the QP (policy droop or
        mppt, a stale group) should too, so that a model whose state is its delays (an ARX)
        has those of consecutive steps."""
        self.history.push(omega_pu, v_mps, p_prev_pu, self._depth)

    def _initial_state(self, st: _Stacks) -> np.ndarray:
        """z0 of every unit (N, nz), each group of units by its models' states() from the history."""
        z0 = np.zeros((self.n, st.nz))
        h = self.history
        for cls, ms, ix in st.state_groups:
            z = cls.states(ms, h.omega[ix], h.v[ix], h.p_before[ix])
            z0[ix, :z.shape[1]] = z
        return z0

    def _enforce_first_step(self, p0, target, lo, hi, fixed=None):
        """Clip to the first block's bounds (lo, hi: rate limits, P bounds, a held share), then
        shift the free units so that the weighted sum equals the (saturated) requirement to
        machine precision; ``fixed`` units (no model) keep their share."""
        p0 = np.clip(p0, lo, hi)
        for _ in range(5):
            r = target - float(self.wn @ p0)
            if abs(r) < 1e-13:
                break
            free = (p0 < hi - 1e-15) if r > 0 else (p0 > lo + 1e-15)
            if fixed is not None:
                free &= ~fixed
            if not free.any():
                break
            p0[free] += r / float(self.wn[free].sum())
            p0 = np.clip(p0, lo, hi)
        return p0

    def _fallback(self, pm, df, kdf, t0, p_max, reason, status="not solved", iters=0):
        p = droop_allocation(pm, df, kdf, self.p_min, p_max)
        err = float(self.wn @ (p - pm) + kdf * df)
        return MpcResult(p, status, int(iters), time.perf_counter() - t0, float("nan"), err, reason,
                         bool(abs(err) > 1e-12))

    # -- the operator's non-QP policies and the last safety net ---------------------------
    def allocate_baseline(self, policy: str, p_mppt_pu, delta_f_hz, kdf_pu_per_hz, reason: str = "",
                          p_max_pu=None, p_avail_pu=None) -> MpcResult:
        """'mppt': P_ref = the baseline (clipped); 'droop': droop_allocation;
        'available_power_order': available_power_order_allocation on p_avail_pu. Same status
        fields as step(); p_max_pu: the upper bounds (a StepBounds field; default p_max)."""
        pm = np.asarray(p_mppt_pu, float)
        p_max = self.p_max if p_max_pu is None else p_max_pu
        if policy == "mppt":
            p = np.clip(pm, self.p_min, p_max)
        elif policy == "droop":
            p = droop_allocation(pm, delta_f_hz, kdf_pu_per_hz, self.p_min, p_max)
        elif policy == "available_power_order":
            pa = np.full(pm.shape, np.nan) if p_avail_pu is None else p_avail_pu
            p = available_power_order_allocation(pm, pa, delta_f_hz, kdf_pu_per_hz, self.w, self.p_min, p_max)
        else:
            raise ValueError(f"not a baseline policy: {policy!r}")
        return MpcResult(p, "not solved", 0, 0.0, float("nan"), float(self.wn @ (p - pm) + kdf_pu_per_hz * delta_f_hz),
                         reason, False)

    def make_safe(self, res: MpcResult, p_mppt_pu) -> MpcResult:
        """Whatever happened, a finite P_ref within bounds: a non-finite one becomes P_MPPT
        (0 where that is not finite either), clipped, and is flagged."""
        if not np.all(np.isfinite(res.p_ref_pu)):
            res.p_ref_pu = droop_allocation(np.nan_to_num(np.asarray(p_mppt_pu, float), nan=0.0), 0.0, 0.0,
                                            self.p_min, self.p_max)
            res.fallback = res.fallback or "non-finite P_ref"
        res.p_ref_pu = np.clip(res.p_ref_pu, self.p_min, self.p_max)
        return res
