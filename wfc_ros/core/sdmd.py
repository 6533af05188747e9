"""Specialised DMD (section III.B): a linear model of a DFIG's rotor speed in a lifted space.

    z_k = psi(omega_k, v_k)            lifted state, eqs. (15)-(16), z[0] = omega
    u_k = [P_ref_k, v_k]               input, eq. (12)
    z_k+1 = A z_k + B u_k              eq. (21), A and B by least squares, eq. (20)

The observable sets are objects (wfc_ros.core.observables): "paper" is eq. (16) as
printed, "inverse" uses exp(-alpha v / omega). numpy only; no rclpy.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg.blas import dger

from wfc_ros.core import models
from wfc_ros.core.models import RHO_MAX, holdout_score
from wfc_ros.core.observables import N_LIFT, OBSERVABLE_SETS, observable_set
from wfc_ros.core.samples import OMEGA_RANGE_PU, P_RANGE_PU, sample_problem

N_INPUT = 2

# Default alpha of the "inverse" set from the exponential cp form (model-data.md):
# e^(-c5/lambda_i) at theta = 0 with lambda = 56.6 omega / v gives exp(-(21/56.6) v / omega).
ALPHA_FROM_CP_INVERSE = 21.0 / 56.6


def lift(omega, v, observables: str = "paper", alpha: float = 0.05) -> np.ndarray:
    """Lifted states z (N, 5) for rotor speeds omega [pu] and winds v [m/s] (eqs. 15-16)."""
    return observable_set(observables).lift(omega, v, alpha)


def regressors(omega, p_ref, v, observables, alpha):
    """(X, Y): X_k = [z_k, u_k] (N-1, 7), Y_k = z_k+1 (N-1, 5) for one contiguous segment."""
    z = lift(omega, v, observables, alpha)
    u = np.column_stack([np.asarray(p_ref, float), np.asarray(v, float)])
    return np.hstack([z[:-1], u[:-1]]), z[1:]


@dataclass
class SdmdModel:
    """A model kind of wfc_ros.core.models: its state is the lift of the latest sample (eq. 29)."""
    A: np.ndarray                 # (5, 5)
    B: np.ndarray                 # (5, 2), inputs [P_ref pu, v m/s]
    observables: str = "paper"
    alpha: float = 0.05
    dt_s: float = 0.1
    residual_rms: float = float("nan")  # one-step rms of z residuals on the fitting data
    n_samples: int = 0
    condition: float = float("nan")     # condition number of the regressor Gram matrix
    method: str = "paper"               # how A, B were fitted: "paper" (eq. 20) or "multistep"

    FORMAT = "wfc_ros.sdmd/1"
    regime = ""                         # fitted on every row, whatever the pitch
    ONLINE_METHOD = "paper"           # the identification node's method that refits it online
    history_steps = 1                   # the lift of the latest sample

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of A; > 1 means predictions grow without bound."""
        return models.spectral_radius(self)

    @property
    def state_key(self):
        return ("lift", self.observables)

    @classmethod
    def states(cls, units, omega, v, p_before) -> np.ndarray:
        """z_k of units sharing one observable set (their models; arrays newest first): the
        lift of each unit's latest sample with its own alpha."""
        return observable_set(units[0].observables).lift(omega[:, 0], v[:, 0], np.array([m.alpha for m in units]))

    def predict_many(self, omega, p_ref, v, starts, u) -> np.ndarray:
        """omega_k+1.. (T, S) from each start k: lift omega_k, v_k once (eq. 29), iterate eq. (21)
        under u (T, S, 2)."""
        z = lift(omega[starts], v[starts], self.observables, self.alpha)
        out = np.empty(u.shape[:2])
        A, B = self.A, self.B
        for k in range(u.shape[0]):
            z = z @ A.T + u[k] @ B.T
            out[k] = z[:, 0]
        return out

    def predict_at(self, omega, p_ref, v, k0: int, u, relift: bool = False) -> np.ndarray:
        """predict() from step k0 of a recorded series (omega_k0, v_k0)."""
        return self.predict(omega[k0], v[k0], u, relift)

    def header(self) -> dict:
        return {"observables": self.observables, "observable_exprs": list(OBSERVABLE_SETS[self.observables].exprs),
                "alpha": float(self.alpha), "delays": 0}

    @classmethod
    def from_state_space(cls, A, B, header: dict, dt_s: float, where: str = "<model>", **info) -> "SdmdModel":
        return cls.from_dict({"format": cls.FORMAT, "observables": header["observables"],
                              "observable_exprs": list(header["observable_exprs"]), "alpha": header["alpha"],
                              "dt_s": dt_s, "A": np.asarray(A).tolist(), "B": np.asarray(B).tolist(), **info}, where)

    def describe(self) -> str:
        return f"alpha {self.alpha:.4g}"

    def predict(self, omega0: float, v0: float, u: np.ndarray, relift: bool = False) -> np.ndarray:
        """Rotor speed omega_1..omega_T for inputs u (T, 2) = [P_ref, v], from omega_0, v_0.

        Default: lift once (eq. 29) and iterate eq. (21), the linear predictor the MPC uses.
        relift=True re-lifts every step from the predicted omega and the known wind u[k, 1]
        (u[0, 1] must be v_0); nonlinear in omega, so for offline prediction only."""
        u = np.asarray(u, float)
        z = lift([omega0], [v0], self.observables, self.alpha)[0]
        out = np.empty(len(u))
        A, B = self.A, self.B
        for k in range(len(u)):
            if relift and k:
                z = lift([z[0]], [u[k, 1]], self.observables, self.alpha)[0]
            z = A @ z + B @ u[k]
            out[k] = z[0]
        return out

    # -- persistence ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"format": self.FORMAT, "observables": self.observables,
                "observable_exprs": list(OBSERVABLE_SETS[self.observables].exprs), "alpha": self.alpha,
                "dt_s": self.dt_s, "A": self.A.tolist(), "B": self.B.tolist(),
                "residual_rms": self.residual_rms, "n_samples": self.n_samples,
                "condition": self.condition, "method": self.method}

    def save(self, path: str | Path) -> None:
        models.save_model(self, path)

    @classmethod
    def from_dict(cls, d: dict, where: str = "<model>") -> "SdmdModel":
        if not isinstance(d, dict) or d.get("format") != cls.FORMAT:
            raise ValueError(f"{where}: not a wfc_ros SDMD model (format 'wfc_ros.sdmd/1' expected)")
        obs = d.get("observables")
        if obs not in OBSERVABLE_SETS:
            raise ValueError(f"{where}: unknown observable set {obs!r}; known: {sorted(OBSERVABLE_SETS)}")
        if list(d.get("observable_exprs", [])) != list(OBSERVABLE_SETS[obs].exprs):
            raise ValueError(f"{where}: observables {d.get('observable_exprs')} differ from this "
                             f"version's '{obs}' set {list(OBSERVABLE_SETS[obs].exprs)}")
        try:
            A = np.asarray(d["A"], float)
            B = np.asarray(d["B"], float)
            alpha = float(d["alpha"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: malformed model: {exc}") from None
        if A.shape != (N_LIFT, N_LIFT) or B.shape != (N_LIFT, N_INPUT):
            raise ValueError(f"{where}: A must be 5x5 and B 5x2, got {A.shape} and {B.shape}")
        if not (np.isfinite(A).all() and np.isfinite(B).all() and np.isfinite(alpha)):
            raise ValueError(f"{where}: A, B and alpha must be finite")
        method = d.get("method", "paper")  # files written before the field existed: eq. (20)
        if method not in METHODS:
            raise ValueError(f"{where}: unknown fit method {method!r}; known: {list(METHODS)}")
        return cls(A, B, obs, alpha, float(d.get("dt_s", 0.1)), float(d.get("residual_rms", np.nan)),
                   int(d.get("n_samples", 0)), float(d.get("condition", np.nan)), method)

    @classmethod
    def load(cls, path: str | Path) -> "SdmdModel":
        try:
            d = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: cannot read model: {exc}") from None
        return cls.from_dict(d, str(path))


models.register_kind(SdmdModel)


# Truncated least squares (as in DMD's truncated SVD): directions of the column-scaled
# regressors whose singular value is below RCOND times the largest are dropped. Near-
# collinear observables (little excitation, e.g. a rotor held at rated speed) otherwise give
# noise-fitted, unstable A. 1e-3 was chosen among 1e-2..1e-6 on development scenarios
# (`wfc table1 --seed 2`); Table I is evaluated on seed 1.
RCOND = 1e-3


def truncated_least_squares(X, Y, rcond: float = RCOND):
    """theta (Y columns x X columns) minimising |Y - X theta^T| on unit-norm columns of X, with
    directions below rcond of the largest singular value dropped; and those singular values."""
    scale = np.sqrt(np.maximum((X * X).sum(axis=0), 1e-300))
    sol, _, _, sv = np.linalg.lstsq(X / scale, Y, rcond=rcond)
    return (sol / scale[:, None]).T, sv


def _solve(gram: np.ndarray, cross: np.ndarray, rcond: float = RCOND):
    """Theta = cross gram^+ (normal equations of eq. 20), truncated like fit(); also returns
    the condition number of the column-scaled Gram matrix."""
    d = np.sqrt(np.maximum(np.diag(gram), 1e-300))  # column scaling for conditioning
    gs = gram / np.outer(d, d)
    ev, V = np.linalg.eigh(gs)
    cond = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    keep = ev > (rcond * rcond) * ev[-1]  # eigenvalues of the Gram = squared singular values
    inv = (V[:, keep] / ev[keep]) @ V[:, keep].T
    theta = ((cross / d) @ inv) / d
    return theta, cond


def eq30_rmse(pred, true) -> float:
    """RMSE of eq. (30) as printed: root of the *sum* of squared errors over the horizon."""
    return float(np.sqrt(np.sum((np.asarray(pred) - np.asarray(true)) ** 2)))


# Candidate exponents, relative to the data: alpha = c / median(omega v) for "paper" (so the
# exponent alpha omega v spans 0.03..3 over the window) and c / median(v / omega) for "inverse".
ALPHA_GRID_RELATIVE = tuple(np.logspace(-1.5, 0.5, 9))


def alpha_candidates(omega, v, observables="paper") -> np.ndarray:
    return np.asarray(ALPHA_GRID_RELATIVE) / observable_set(observables).typical_argument(omega, v)


def select_alpha(omega, p_ref, v, observables="paper", candidates=None, holdout: float = 0.2,
                 horizon: int = 100, rcond: float = None, rho_max: float = RHO_MAX
                 ) -> tuple[float, dict]:
    """alpha by validation on the window's own data (never on evaluation scenarios).

    For each candidate, fit eq. (20) on the first (1 - holdout) of the window and score the
    held-back rest by horizon-step prediction (holdout_score); candidates whose A has a
    spectral radius above rho_max are skipped (ValueError if none is left). Returns the best
    alpha and {alpha: score}. A user with another turbine gets alpha from that turbine's data."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    rcond = RCOND if rcond is None else rcond
    n_fit = int(round(len(omega) * (1.0 - holdout)))
    if n_fit < 10 or len(omega) - n_fit <= horizon:
        raise ValueError(f"window of {len(omega)} samples too short for a {holdout:.0%} holdout "
                         f"with a {horizon}-step horizon")
    if candidates is None:
        candidates = alpha_candidates(omega[:n_fit], v[:n_fit], observables)
    scores = {}
    for a in candidates:
        try:
            m = fit(omega[:n_fit], p_ref[:n_fit], v[:n_fit], observables, float(a), rcond=rcond)
            ok = m.spectral_radius <= rho_max
            scores[float(a)] = (holdout_score(m, omega[n_fit:], p_ref[n_fit:], v[n_fit:], horizon)
                                if ok else np.inf)
        except (np.linalg.LinAlgError, ValueError):
            scores[float(a)] = np.inf
    best = min(scores, key=scores.get)
    if not np.isfinite(scores[best]):
        raise ValueError("no alpha candidate gives a stable model that predicts the holdout")
    return best, scores


def choose_alpha(omega, p_ref, v, observables: str = "paper", rcond: float = None) -> tuple[float, bool]:
    """alpha by select_alpha among the candidates whose model is strictly stable, else the best
    holdout score among all (ValueError if none predicts the holdout); and whether it was the
    stable choice."""
    try:
        return select_alpha(omega, p_ref, v, observables, rcond=rcond)[0], True
    except ValueError:
        return select_alpha(omega, p_ref, v, observables, rcond=rcond, rho_max=math.inf)[0], False


def fit(omega, p_ref, v, observables: str = "paper", alpha: float | None = None, dt_s: float = 0.1,
        segments=None, rcond: float = RCOND, method: str = "paper") -> SdmdModel:
    """Batch fit on samples at a fixed step: least squares of eq. (20) (method "paper"),
    refined by the multi-step prediction-error fit (method "multistep", refine_multistep).

    ``alpha=None`` selects alpha by holdout validation on these samples (select_alpha,
    preferring candidates with a spectral radius <= RHO_MAX).
    ``segments``: optional list of (start, stop) index ranges of contiguous data; pairs
    (k, k+1) are formed only inside a segment (see clean_samples)."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    if alpha is None:
        if segments:
            raise ValueError("alpha=None (holdout selection) needs one contiguous segment")
        alpha, _ = choose_alpha(omega, p_ref, v, observables, rcond)
    segs = segments or [(0, len(omega))]
    xs, ys = [], []
    for a, b in segs:
        if b - a >= 2:
            x, y = regressors(omega[a:b], p_ref[a:b], v[a:b], observables, alpha)
            xs.append(x)
            ys.append(y)
    if not xs:
        raise ValueError("need at least two consecutive samples to fit")
    X, Y = np.vstack(xs), np.vstack(ys)
    theta, sv = truncated_least_squares(X, Y, rcond)
    cond = float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else float("inf")  # of the Gram matrix
    res = Y - X @ theta.T
    model = SdmdModel(theta[:, :N_LIFT].copy(), theta[:, N_LIFT:].copy(), observables, alpha, dt_s,
                      float(np.sqrt(np.mean(res ** 2))), len(X), cond)
    if method == "multistep":
        return refine_multistep(model, omega, p_ref, v, segments=segments)
    if method != "paper":
        raise ValueError(f"unknown fit method {method!r}; known: {list(METHODS)}")
    return model


# Models used for control need the P_ref -> omega gain, which open-loop prediction with the
# known P_ref does not reward: when P_ref mostly follows P_MPPT(omega) (in the span of
# [omega, omega^2]) a strong truncation drops that direction, and a weak one can give an
# unstable A. fit_for_control keeps as much of the input direction as it can: the weakest
# truncation in RCOND_CONTROL whose model (alpha by holdout) is fit for control
# (models.unfit_for_control: stable, and more P_ref slows the rotor at once and over 10 s).
# Selecting the level by the holdout score instead was tried: it favours strong truncation,
# and the closed loop was worse (gamma 8.5e-3 against 4.8e-3, seed 1).
RCOND_CONTROL = (1e-5, 1e-4, 1e-3, 1e-2)


def fit_for_control(omega, p_ref, v, observables: str = "paper", dt_s: float = 0.1) -> SdmdModel:
    """A model for the MPC: fit() at the weakest truncation whose model is fit for control.

    If no level qualifies, the plain fit(alpha=None) is returned (models.unfit_for_control
    says why; the MPC refuses it)."""
    for rc in RCOND_CONTROL:
        try:
            alpha, _ = select_alpha(omega, p_ref, v, observables, rcond=rc)
        except ValueError:
            continue
        m = fit(omega, p_ref, v, observables, alpha, dt_s, rcond=rc)
        if not models.unfit_for_control(m):
            return m
    return fit(omega, p_ref, v, observables, None, dt_s)


# -- prediction-error (multi-step) fit ---------------------------------------------------
# Eq. (20) minimises one-step residuals of every observable; the MPC uses only omega = z[0],
# iterated over its horizon from one lift (eq. 29). The multi-step fit minimises exactly that
# error: the eq.-(30) error of horizon-step predictions of omega from starts every ``stride``
# samples, over A and B, by Levenberg-Marquardt from the least-squares solution.
MULTISTEP_HORIZON = 100      # steps, Table I's and the MPC's 10 s
MULTISTEP_STRIDE = 25        # a start every 2.5 s
MULTISTEP_ITERATIONS = 30    # Levenberg-Marquardt iterations: about 0.6 s for 6000 samples, one core
METHODS = ("paper", "multistep")


def _starts(n: int, horizon: int, stride: int, segments=None) -> np.ndarray:
    segs = segments or [(0, n)]
    return np.concatenate([np.arange(a, b - horizon, stride) for a, b in segs if b - a > horizon]
                          or [np.zeros(0, int)]).astype(int)


def _trajectory(theta, z0, U):
    """Lift-once predictions from z0 (S, n) under inputs U (T, S, m) with [A | B] = theta:
    the regressors X (T, S, n + m) = [z_k, u_k] and omega y (T, S) = z_k+1[0]."""
    n = z0.shape[1]
    T, S, m = U.shape
    X = np.empty((T, S, n + m))
    X[:, :, n:] = U
    z = z0
    for k in range(T):
        X[k, :, :n] = z
        z = X[k] @ theta.T
    y = np.empty((T, S))
    y[:-1] = X[1:, :, 0]
    y[-1] = z[:, 0]
    return X, y


def _jacobian(theta, X, blocks: int = 4):
    """d y_k / d theta_ac = sum_{i <= k} (e0' A^(k-i))_a X_i,c, as (n, T, S, n + m): products of
    the impulse responses' lower-triangular Toeplitz matrices with the regressors, by row
    blocks so that the zeros above the diagonal are mostly skipped."""
    n = theta.shape[0]
    T, S, d = X.shape
    h = np.empty((T, n))            # e0' A^j
    c = np.zeros(n)
    c[0] = 1.0
    A = theta[:, :n]
    for j in range(T):
        h[j] = c
        c = c @ A
    lag = np.arange(T)[:, None] - np.arange(T)[None, :]
    L = np.where(lag >= 0, h[np.clip(lag, 0, None)].transpose(2, 0, 1), 0.0)   # (n, T, T)
    Xr = X.reshape(T, S * d)
    J = np.empty((n, T, S * d))
    edges = np.linspace(0, T, blocks + 1).astype(int)
    for k0, k1 in zip(edges[:-1], edges[1:]):
        J[:, k0:k1] = (L[:, k0:k1, :k1].reshape(n * (k1 - k0), k1) @ Xr[:k1]).reshape(n, k1 - k0, S * d)
    return J.reshape(n, T, S, d)


def _normal_equations(J, r):
    """J'J and J'r of the Jacobian (n, T, S, d), theta = [A | B] row-major."""
    n, d = J.shape[0], J.shape[3]
    Jt = np.ascontiguousarray(J.transpose(1, 2, 0, 3)).reshape(-1, n * d)
    return Jt.T @ Jt, Jt.T @ r.reshape(-1)


def levenberg_marquardt(theta, z0, U, Y, iterations: int = MULTISTEP_ITERATIONS):
    """min over theta = [A | B] of sum (y - Y)^2 by Levenberg-Marquardt on the normal
    equations, scaled by the Jacobian's column norms, with Nielsen's damping
    update; returns theta and the costs, first to last (each iteration that lowered it)."""
    X, y = _trajectory(theta, z0, U)
    r = y - Y
    cost = float(r.ravel() @ r.ravel())
    costs = [cost]
    mu, nu = 1e-3, 2.0
    for _ in range(iterations):
        G, g = _normal_equations(_jacobian(theta, X), r)
        dscale = np.sqrt(np.diag(G))
        dscale[dscale == 0.0] = 1.0
        Gs, gs = G / np.outer(dscale, dscale), g / dscale
        while mu < 1e16:
            try:
                hs = -np.linalg.solve(Gs + mu * np.eye(len(gs)), gs)
            except np.linalg.LinAlgError:
                mu, nu = mu * nu, nu * 2.0
                continue
            trial = theta + (hs / dscale).reshape(theta.shape)
            with np.errstate(all="ignore"):
                Xt, yt = _trajectory(trial, z0, U)
                rt = yt - Y
                ct = float(rt.ravel() @ rt.ravel())
                gain = (cost - ct) / -(2.0 * hs @ gs + hs @ Gs @ hs)   # actual over predicted decrease
            if np.isfinite(ct) and gain > 0.0:
                theta, X, r, cost = trial, Xt, rt, ct
                mu, nu = mu * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), 2.0
                break
            mu, nu = mu * nu, nu * 2.0
        else:
            break        # no step lowers the cost: a minimum to the solver's precision
        costs.append(cost)
    return theta, costs


def multistep_problem(model: SdmdModel, omega, p_ref, v, horizon: int = MULTISTEP_HORIZON,
                      stride: int = MULTISTEP_STRIDE, segments=None):
    """What the multi-step fit minimises, for model's lift and alpha: the lifted starts z0
    (S, n), the inputs U (T, S, 2) and the omega to predict Y (T, S); the objective of [A | B]
    is sum((_trajectory(theta, z0, U)[1] - Y) ** 2)."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    st = _starts(len(omega), horizon, stride, segments)
    if st.size < 2:
        raise ValueError(f"the multi-step fit needs windows longer than {horizon} samples")
    z0 = lift(omega[st], v[st], model.observables, model.alpha)
    idx = st[None, :] + np.arange(horizon)[:, None]                     # (T, S)
    return z0, np.stack([p_ref[idx], v[idx]], axis=-1), omega[idx + 1]


def refine_multistep(model: SdmdModel, omega, p_ref, v, horizon: int = MULTISTEP_HORIZON,
                     stride: int = MULTISTEP_STRIDE, iterations: int = MULTISTEP_ITERATIONS,
                     segments=None) -> SdmdModel:
    """model's A and B refitted to minimise the omega error of horizon-step lift-once
    predictions (prediction-error method), started from model; same lift and alpha."""
    z0, U, Y = multistep_problem(model, omega, p_ref, v, horizon, stride, segments)
    theta = np.hstack([model.A, model.B])
    with np.errstate(all="ignore"):
        r0 = _trajectory(theta, z0, U)[1] - Y
    if not np.all(np.abs(r0) < 1e6):
        raise ValueError("the least-squares start diverges over the horizon")
    theta, _ = levenberg_marquardt(theta, z0, U, Y, iterations)
    n = model.A.shape[0]
    return SdmdModel(theta[:, :n].copy(), theta[:, n:].copy(), model.observables, model.alpha, model.dt_s,
                     model.residual_rms, model.n_samples, model.condition, method="multistep")


def _fit_paper(omega, p_ref, v, dt_s: float = 0.1, pitch_deg=None, for_control: bool = False,
               observables: str = "paper") -> SdmdModel:
    """The paper's eq. (20) (the registry's "paper"): for control, fit_for_control's truncation;
    otherwise the plain least squares, alpha by holdout. The pitch is not an SDMD input."""
    if for_control:
        return fit_for_control(omega, p_ref, v, observables, dt_s)
    return fit(omega, p_ref, v, observables, None, dt_s)


def _fit_multistep(omega, p_ref, v, dt_s: float = 0.1, pitch_deg=None, for_control: bool = False,
                   observables: str = "paper") -> SdmdModel:
    """The paper's fit refined by the multi-step prediction-error fit (the registry's "multistep")."""
    m = _fit_paper(omega, p_ref, v, dt_s, for_control=for_control, observables=observables)
    return refine_multistep(m, omega, p_ref, v)


models.register_fitter("paper", SdmdModel, _fit_paper, "SDMD", when_unfit="use",
                       doc="eq. (20) least squares of the lifted state (fit_for_control for the MPC)")
models.register_fitter("multistep", SdmdModel, _fit_multistep, "multi-step", when_unfit="warn",
                       doc="eq. (20)'s model refined by the multi-step prediction-error fit")


def select_method(omega, p_ref, v, observables: str = "paper", alpha: float | None = None,
                  methods=METHODS, holdout: float = 0.2, horizon: int = MULTISTEP_HORIZON) -> tuple[str, dict]:
    """The fit method by validation on the window's own data: each method fitted on the first
    (1 - holdout) and scored on the held-back rest (holdout_score, the multi-step error the
    MPC's predictor makes); returns the best and {method: score}. ``alpha=None``: alpha by
    holdout on the fitting part (select_alpha), shared by every method."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    n_fit = int(round(len(omega) * (1.0 - holdout)))
    if n_fit <= horizon + 1 or len(omega) - n_fit <= horizon:
        raise ValueError(f"window of {len(omega)} samples too short to validate methods over a "
                         f"{horizon}-step horizon with a {holdout:.0%} holdout")
    if alpha is None:
        alpha, _ = choose_alpha(omega[:n_fit], p_ref[:n_fit], v[:n_fit], observables)
    base = fit(omega[:n_fit], p_ref[:n_fit], v[:n_fit], observables, alpha)
    scores = {}
    for name in methods:
        try:
            m = base if name == "paper" else fit(omega[:n_fit], p_ref[:n_fit], v[:n_fit], observables,
                                                 alpha, method=name)
            scores[name] = holdout_score(m, omega[n_fit:], p_ref[n_fit:], v[n_fit:], horizon)
        except (np.linalg.LinAlgError, ValueError):
            scores[name] = math.inf
    best = min(scores, key=scores.get)
    if not math.isfinite(scores[best]):
        raise ValueError("no fit method predicts the holdout")
    return best, scores


class SlidingGram:
    """sum r r^T over the last ``window`` rows r added (or, with forgetting < 1, every row, the
    older ones faded by forgetting per row), updated in place by BLAS's rank-one dger: one call
    for the newest row and one for the row that leaves the window. skip() takes a place in the
    window without a row (a sample whose row is left out)."""

    def __init__(self, n: int, window: int, forgetting: float = 1.0):
        self.F = np.zeros((n, n), order="F")
        self.window, self.forgetting = int(window), float(forgetting)
        self._rows: list = []
        self._head = 0
        self._n_rows = 0

    def add(self, row: np.ndarray) -> None:
        if self.forgetting < 1.0:
            self.F *= self.forgetting
        self.F = dger(1.0, row, row, a=self.F, overwrite_a=1)
        if self.forgetting < 1.0:
            return
        self._n_rows += 1
        self._push(row)

    def skip(self) -> None:
        if self.forgetting == 1.0:
            self._push(None)

    def _push(self, row) -> None:
        self._rows.append(row)
        if len(self._rows) - self._head > self.window:
            old = self._rows[self._head]
            self._rows[self._head] = None
            self._head += 1
            if old is not None:
                self._n_rows -= 1
                self.F = dger(-1.0, old, old, a=self.F, overwrite_a=1)
            if self._head > 4 * self.window:   # compact the list occasionally
                self._rows = self._rows[self._head:]
                self._head = 0

    @property
    def n_pairs(self) -> int:
        """Rows in the window (-1 with forgetting, which keeps no window)."""
        return self._n_rows if self.forgetting == 1.0 else -1

    @property
    def n_places(self) -> int:
        """Rows and skipped places in the window."""
        return len(self._rows) - self._head


class RecursiveSdmd:
    """Sliding-window least squares of eq. (20) with O(1) cost per sample in the window length.

    Keeps the Gram matrices G = sum x x^T and C = sum y x^T over the last ``window`` pairs
    (adding the newest, subtracting the oldest), optionally with exponential forgetting
    (0 < forgetting <= 1; with forgetting < 1 old pairs fade instead of being subtracted).
    """

    def __init__(self, observables="paper", alpha=0.05, window: int = 6000, forgetting: float = 1.0,
                 dt_s: float = 0.1):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError("forgetting must be in (0, 1]")
        self.observables, self.alpha, self.window = observables, alpha, int(window)
        self._set = observable_set(observables)
        self.forgetting, self.dt_s = float(forgetting), dt_s
        d = N_LIFT + N_INPUT
        # One Gram of the stacked pair w = [x, y] (12 x 12): G = sum x x^T and C = sum y x^T are
        # its blocks (SlidingGram: one dger per sample, where numpy's outer products cost several).
        self._gram = SlidingGram(d + N_LIFT, self.window, self.forgetting)
        self._last = None  # [z, u] of the previous sample, as floats

    def reset_segment(self):
        """Break continuity (a gap or a rejected sample): the next sample starts a new pair."""
        self._last = None

    def add(self, omega: float, p_ref: float, v: float) -> None:
        v = float(v)    # plain floats: numpy scalars make the per-sample arithmetic slower
        zu = self._set.lift_one(omega, v, self.alpha) + [float(p_ref), v]  # z, then u
        if self._last is not None:
            self._gram.add(np.array(self._last + zu[:N_LIFT]))     # x = [z, u] before, y = z now
        self._last = zu

    @property
    def G(self) -> np.ndarray:
        """sum of x x^T over the window, x = [z_k, u_k] (7 x 7)."""
        return self._gram.F[:N_LIFT + N_INPUT, :N_LIFT + N_INPUT]

    @property
    def C(self) -> np.ndarray:
        """sum of z_k+1 x^T over the window (5 x 7)."""
        return self._gram.F[N_LIFT + N_INPUT:, :N_LIFT + N_INPUT]

    @property
    def n_pairs(self) -> int:
        return self._gram.n_pairs

    def model(self) -> SdmdModel:
        theta, cond = _solve(self.G, self.C)
        return SdmdModel(theta[:, :N_LIFT].copy(), theta[:, N_LIFT:].copy(), self.observables,
                         self.alpha, self.dt_s, float("nan"), max(self.n_pairs, 0), cond)


@dataclass
class CleanReport:
    segments: list           # (start, stop) index ranges of usable contiguous samples
    rejected_nonfinite: int = 0
    rejected_range: int = 0
    rejected_wind: int = 0
    rejected_stamp: int = 0  # non-monotonic or duplicated stamps
    gaps: int = 0            # breaks larger than 1.5 dt


def clean_samples(t_s, omega, p_ref, v, dt_s: float = 0.1, omega_range=OMEGA_RANGE_PU,
                  p_range=P_RANGE_PU) -> CleanReport:
    """Split a sample stream into contiguous usable segments; count every rejection.

    Rejected (never inside a segment), by wfc_ros.core.samples.sample_problem: NaN/inf, omega
    or P_ref out of range, wind <= 0, stamps that do not increase. A gap longer than 1.5 dt
    ends a segment."""
    t, w, p, vv = (np.asarray(a, float) for a in (t_s, omega, p_ref, v))
    rep = CleanReport(segments=[])
    start, last_t = None, None
    for i in range(len(t)):
        bad = sample_problem(t[i], w[i], p[i], vv[i], last_t, omega_range, p_range)
        if bad:
            setattr(rep, bad[0], getattr(rep, bad[0]) + 1)
            if start is not None:
                rep.segments.append((start, i))
                start = None
            continue
        if start is not None and t[i] - last_t > 1.5 * dt_s:
            rep.gaps += 1
            rep.segments.append((start, i))
            start = None
        if start is None:
            start = i
        last_t = t[i]
    if start is not None:
        rep.segments.append((start, len(t)))
    return rep
