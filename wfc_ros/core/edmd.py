"""EDMD benchmark of Table I: omega plus 100 Gaussian radial basis functions of (omega, v).

    z_k = [omega_k, rbf_1(x_k) .. rbf_m(x_k)],  x_k = (omega_k / s_omega, v_k / s_v)
    rbf_i(x) = exp(-(shape |x - c_i|)^2)          (pykoop's 'gaussian' RbfLiftingFn)
    z_k+1 = A z_k + B u_k,  u_k = [P_ref_k, v_k]  fitted by ridge least squares

The dictionary is generic (no turbine knowledge): centres are a k-means-free, deterministic
choice, the m samples of the window nearest to a regular quantile grid in (omega, v).
numpy only; tested against pykoop (test/test_edmd.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_CENTERS = 100


def _grid_centers(x: np.ndarray, m: int) -> np.ndarray:
    """m centres on a sqrt(m) x sqrt(m) quantile grid of the (scaled) data x (N, 2)."""
    n = int(round(np.sqrt(m)))
    if n * n != m:
        raise ValueError(f"number of centres must be a square, got {m}")
    q = (np.arange(n) + 0.5) / n
    g0, g1 = np.quantile(x[:, 0], q), np.quantile(x[:, 1], q)
    return np.array([(a, b) for a in g0 for b in g1])


@dataclass
class EdmdModel:
    A: np.ndarray            # (m+1, m+1)
    B: np.ndarray            # (m+1, 2)
    centers: np.ndarray      # (m, 2) in scaled coordinates
    scale: np.ndarray        # (2,) s_omega, s_v
    shape: float
    ridge: float
    dt_s: float = 0.1

    @property
    def dim(self) -> int:
        return self.A.shape[0]

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    def predict_at(self, omega, p_ref, v, k0: int, u, relift: bool = False) -> np.ndarray:
        """predict() from step k0 of a recorded series (as SdmdModel.predict_at)."""
        return self.predict(omega[k0], v[k0], u, relift)

    def lift(self, omega, v) -> np.ndarray:
        return lift_rbf(omega, v, self.centers, self.scale, self.shape)

    def predict(self, omega0: float, v0: float, u: np.ndarray, relift: bool = False) -> np.ndarray:
        """As SdmdModel.predict: lift once and iterate, or re-lift with the known wind."""
        u = np.asarray(u, float)
        z = self.lift([omega0], [v0])[0]
        out = np.empty(len(u))
        for k in range(len(u)):
            if relift and k:
                z = self.lift([z[0]], [u[k, 1]])[0]
            z = self.A @ z + self.B @ u[k]
            out[k] = z[0]
        return out


def lift_rbf(omega, v, centers, scale, shape) -> np.ndarray:
    x = np.column_stack([np.atleast_1d(omega), np.atleast_1d(v)]) / scale
    r2 = ((x[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1)
    return np.hstack([x[:, :1] * scale[0], np.exp(-(shape * shape) * r2)])


def fit_edmd(omega, p_ref, v, n_centers: int = N_CENTERS, shape: float = 1.0,
             ridge: float = 1e-8, dt_s: float = 0.1, breaks=()) -> EdmdModel:
    """Ridge least squares of z_k+1 = A z_k + B u_k on one contiguous window, or on windows
    joined end to end (``breaks``: the last index of each but the final one; the pairs that
    would cross them are left out).

    Solves (X^T X / q + ridge I) Theta = X^T Y / q, the regularised normal equations
    (pykoop.Edmd with alpha = ridge * q solves the same)."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    scale = np.array([omega.std() or 1.0, v.std() or 1.0])
    x = np.column_stack([omega, v]) / scale
    centers = _grid_centers(x, n_centers)
    z = lift_rbf(omega, v, centers, scale, shape)
    X = np.hstack([z[:-1], np.column_stack([p_ref, v])[:-1]])
    Y = z[1:]
    if len(breaks):
        keep = np.ones(len(X), bool)
        keep[np.asarray(breaks, int)] = False
        X, Y = X[keep], Y[keep]
    q = len(X)
    G = X.T @ X / q + ridge * np.eye(X.shape[1])
    theta = np.linalg.lstsq(G, X.T @ Y / q, rcond=None)[0].T
    m = z.shape[1]
    return EdmdModel(theta[:, :m].copy(), theta[:, m:].copy(), centers, scale, shape, ridge, dt_s)
