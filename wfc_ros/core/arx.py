"""A linear rotor-speed predictor on delay coordinates (ARX), fitted by least squares.

    omega_k+1 = sum_{i<L} (a_i omega_k-i + c_i v_k-i + b_i P_ref,k-i) + d

Eq. (20) regresses z_k+1 on z_k and u_k alone. Its residual is not white (the converter's
lag, the pitch loop and the rotor-effective wind act over seconds), and in the histories
P_ref mostly follows the unit's own MPPT order, a function of omega, so the one-step fit
trades the P_ref direction against the omega terms (docs/results.md). With L delays the
residual whitens and one-step least squares stays consistent under that feedback (the
direct method of closed-loop identification). The model is linear in its delays, so the
lift-once and the re-lifted predictions are the same, and its response to a P_ref step does
not depend on the state. L, and how much of the latest history to fit, are chosen by
validation on the window's own latest samples (select_arx). numpy only; no rclpy.

That one response is the window's; the plant's is not one. Above rated wind the pitch loop
holds the speed and takes back most of a P_ref step within seconds; below it the rotor
answers the whole step. A window that holds both regimes gives a curve between them that is
right for neither. Given the blade pitch (a SCADA measurement), each candidate is therefore
fitted on the window's rows of the current pitch regime (pitch_regime) only.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgWarning, cho_factor, cho_solve

from wfc_ros.core import models
from wfc_ros.core.models import holdout_score
from wfc_ros.core.sdmd import SlidingGram

ARX_FORMAT = "wfc_ros.arx/1"

LAG_CANDIDATES = (5, 10, 20)   # 0.5-2 s of delays at 0.1 s: the converter's and the pitch loop's time scales
# Fitting windows (samples at 0.1 s: 1, 2 and 5 min, and the whole history). The rotor is
# nonlinear, so a linear model of the latest minutes can beat one of the whole history.
WINDOW_CANDIDATES = (600, 1200, 3000)
HOLDOUT_STEPS = 300            # the latest 30 s score the candidates: 8 starts of a 10 s horizon
# The pitch regime: above fine pitch the pitch loop regulates the speed. 0.1 deg was chosen on
# Table I's development seed 2 against 0.5 and 2 deg (10 s gain error 11-12 % against 12-20 %
# with 5 min windows).
PITCH_ACTIVE_DEG = 0.1
REGIME_MIN_ROWS = 300          # fewer rows of the current regime in a window (30 s): fit all its rows
REGIMES = ("", "pitch_off", "pitch_on")   # "": all rows (no pitch given, or too few of the regime)


def pitch_regime(pitch_deg) -> np.ndarray:
    """True where the pitch loop is active (blade pitch above PITCH_ACTIVE_DEG)."""
    return np.asarray(pitch_deg, float) > PITCH_ACTIVE_DEG


def regime_name(on: bool) -> str:
    return "pitch_on" if on else "pitch_off"


@dataclass
class ArxModel:
    """A model kind of wfc_ros.core.models: its state is the unit's own delays,
    z_k = [omega_k..omega_k-L+1, v_k-1..v_k-L+1, P_ref,k-1..P_ref,k-L+1, 1] (3 L - 1 states)."""
    lags: int
    a: np.ndarray        # (L,) on omega_k .. omega_k-L+1
    c: np.ndarray        # (L,) on v_k .. v_k-L+1 [m/s]
    b: np.ndarray        # (L,) on P_ref,k .. P_ref,k-L+1 [pu]
    d: float             # constant
    dt_s: float = 0.1
    residual_rms: float = float("nan")   # one-step rms of the omega residuals on the fitting data
    n_samples: int = 0
    method: str = "arx"
    window: int = 0      # samples of the latest history it was fitted on (select_arx), 0 if not chosen
    regime: str = ""     # the pitch regime of the rows it was fitted on (REGIMES; "" = all rows)
    condition: float = float("nan")

    FORMAT = ARX_FORMAT
    ONLINE_METHOD = "arx"           # the identification node's method that refits it online

    @property
    def history_steps(self) -> int:
        return self.lags

    @property
    def state_key(self):
        return ("delays", self.lags)

    @property
    def spectral_radius(self) -> float:
        """Largest |root| of the omega recursion's characteristic polynomial; > 1 diverges."""
        return float(np.max(np.abs(np.roots(np.concatenate([[1.0], -self.a]))))) if self.lags > 1 \
            else float(abs(self.a[0]))

    def _state_space(self):
        """(A, B) of z_k+1 = A z_k + B [P_ref,k, v_k]: the same predictor, in the form the MPC
        condenses."""
        L = self.lags
        n = 3 * L - 1
        A, B = np.zeros((n, n)), np.zeros((n, 2))
        iv, ip = L, 2 * L - 1                       # first v delay, first P_ref delay
        A[0, :L] = self.a
        A[0, iv:iv + L - 1] = self.c[1:]
        A[0, ip:ip + L - 1] = self.b[1:]
        A[0, -1] = self.d
        B[0] = self.b[0], self.c[0]
        for first, size in ((0, L), (iv, L - 1), (ip, L - 1)):
            if size > 1:   # delay lines
                A[first + 1:first + size, first:first + size - 1] += np.eye(size - 1)
        if L > 1:
            B[iv, 1] = B[ip, 0] = 1.0               # the newest delay of each input
        A[-1, -1] = 1.0                             # the constant
        return A, B

    @property
    def A(self) -> np.ndarray:
        return self._state_space()[0]

    @property
    def B(self) -> np.ndarray:
        return self._state_space()[1]

    @classmethod
    def states(cls, units, omega, v, p_before) -> np.ndarray:
        """z_k of units with the same number of delays, from their latest samples (newest first)."""
        return delay_state(units[0].lags, omega, v, p_before)

    def predict(self, omega_past, u_past, u) -> np.ndarray:
        """omega_1..omega_T for inputs u (T, 2) = [P_ref, v] from step 0 on, given omega_-L+1..omega_0
        (omega_past, (L,) oldest first) and the inputs [P_ref, v] of steps -L+1..-1 (u_past,
        (L-1, 2) oldest first)."""
        return self._predict_delays(np.asarray(omega_past, float)[None],
                                    np.asarray(u_past, float).reshape(1, self.lags - 1, 2),
                                    np.asarray(u, float)[:, None, :])[:, 0]

    def predict_at(self, omega, p_ref, v, k0: int, u, relift: bool = False) -> np.ndarray:
        """predict() from step k0 of a recorded series, its delays before k0 included (linear in
        them: there is nothing to re-lift)."""
        a = k0 - self.lags + 1
        return self.predict(omega[a:k0 + 1], np.column_stack([p_ref[a:k0], v[a:k0]]), u)

    def predict_many(self, omega, p_ref, v, starts, u) -> np.ndarray:
        """omega_k+1.. (T, S) from each start k of the recorded (omega, p_ref, v), its delays
        before k included, under inputs u (T, S, 2)."""
        L = self.lags
        starts = np.asarray(starts)
        past = starts[:, None] + np.arange(-L + 1, 0)[None, :]                    # (S, L-1)
        return self._predict_delays(omega[starts[:, None] + np.arange(-L + 1, 1)],
                                    np.stack([p_ref[past], v[past]], axis=-1), u)

    def _predict_delays(self, omega_past, u_past, u) -> np.ndarray:
        """For S starts at once: omega_past (S, L), u_past (S, L-1, 2), u (T, S, 2); returns (T, S)."""
        L = self.lags
        T, S, _ = u.shape
        w = np.empty((S, L + T))
        p = np.empty((S, L - 1 + T))
        v = np.empty((S, L - 1 + T))
        w[:, :L] = omega_past
        p[:, :L - 1], v[:, :L - 1] = u_past[:, :, 0], u_past[:, :, 1]
        p[:, L - 1:], v[:, L - 1:] = u[:, :, 0].T, u[:, :, 1].T
        a, b, c = self.a[::-1], self.b[::-1], self.c[::-1]     # oldest first, as the windows below
        for k in range(T):
            w[:, L + k] = w[:, k:L + k] @ a + p[:, k:L + k] @ b + v[:, k:L + k] @ c + self.d
        return w[:, L:].T

    def step_response(self, steps: int) -> np.ndarray:
        """delta omega over `steps` for a unit P_ref step from step 0 on (per pu): the same from
        any state, since the model is linear."""
        L = self.lags
        dw = np.zeros(L + steps)
        for k in range(steps):
            dw[L + k] = dw[k:L + k] @ self.a[::-1] + self.b[:min(k + 1, L)].sum()
        return dw[L:]

    @property
    def step_response_10s(self) -> float:
        """delta omega per pu of P_ref after 10 s."""
        return float(self.step_response(int(round(10.0 / self.dt_s)))[-1])

    def state_names(self) -> list:
        """z[1:] as expressions of delayed samples (KoopmanModel's observable_exprs)."""
        L = self.lags
        return ([f"w[k-{i}]" for i in range(1, L)] + [f"v[k-{i}]" for i in range(1, L)]
                + [f"P_ref[k-{i}]" for i in range(1, L)] + ["1"])

    def header(self) -> dict:
        """KoopmanModel's fields for an ARX (msg_schemas/README.md): no lift, so no alpha; the
        observable set is named "arx" and its expressions are the delays."""
        return {"observables": "arx", "observable_exprs": self.state_names(), "alpha": float("nan"),
                "delays": self.lags}

    @classmethod
    def from_state_space(cls, A, B, header: dict, dt_s: float = 0.1, where: str = "<model>",
                         **info) -> "ArxModel":
        """The ArxModel whose (A, B) these are; ValueError if (A, B) is not that form."""
        A, B = np.asarray(A, float), np.asarray(B, float)
        L = int(header["delays"])
        n = 3 * L - 1
        if L < 1 or A.shape != (n, n) or B.shape != (n, 2):
            raise ValueError(f"{where}: an ARX with {L} delays has A {n}x{n} and B {n}x2, got {A.shape} and {B.shape}")
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            raise ValueError(f"{where}: A and B must be finite")
        iv, ip = L, 2 * L - 1
        m = cls(L, A[0, :L].copy(), np.concatenate([[B[0, 1]], A[0, iv:iv + L - 1]]),
                np.concatenate([[B[0, 0]], A[0, ip:ip + L - 1]]), float(A[0, -1]), dt_s)
        if not (np.array_equal(m.A[1:], A[1:]) and np.array_equal(m.B[1:], B[1:])):
            raise ValueError(f"{where}: A and B are not the delay-state form of an ARX with {L} delays")
        for k, x in info.items():
            setattr(m, k, x)
        return m

    def describe(self) -> str:
        return f"{self.lags} delays"

    def to_dict(self) -> dict:
        return {"format": ARX_FORMAT, "method": self.method, "lags": self.lags, "a": self.a.tolist(),
                "c": self.c.tolist(), "b": self.b.tolist(), "d": self.d, "dt_s": self.dt_s,
                "residual_rms": self.residual_rms, "n_samples": self.n_samples, "window": self.window,
                "regime": self.regime}

    def save(self, path) -> None:
        models.save_model(self, path)

    @classmethod
    def from_dict(cls, d: dict, where: str = "<model>") -> "ArxModel":
        if not isinstance(d, dict) or d.get("format") != ARX_FORMAT:
            raise ValueError(f"{where}: not a wfc_ros ARX model (format {ARX_FORMAT!r} expected)")
        try:
            L = int(d["lags"])
            a, b, c = (np.asarray(d[k], float) for k in ("a", "b", "c"))
            m = cls(L, a, c, b, float(d["d"]), float(d.get("dt_s", 0.1)), float(d.get("residual_rms", np.nan)),
                    int(d.get("n_samples", 0)), window=int(d.get("window", 0)), regime=d.get("regime", ""))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: malformed ARX model: {exc}") from None
        if m.regime not in REGIMES:
            raise ValueError(f"{where}: unknown pitch regime {m.regime!r}; known: {list(REGIMES)}")
        if L < 1 or any(x.shape != (L,) for x in (a, b, c)):
            raise ValueError(f"{where}: a, b and c must each hold lags = {L} values")
        if not all(np.isfinite(x).all() for x in (a, b, c)) or not np.isfinite(m.d):
            raise ValueError(f"{where}: the ARX coefficients must be finite")
        return m


models.register_kind(ArxModel)


def delay_state(lags: int, omega, v, p_ref_before) -> np.ndarray:
    """ArxModel's z_k from delays, newest first along the last axis (one unit, or units
    stacked along the first): [omega_k..omega_k-L+1, v_k-1..v_k-L+1, P_ref,k-1..P_ref,k-L+1, 1]."""
    L = lags
    omega, v, p = (np.asarray(x, float) for x in (omega, v, p_ref_before))
    one = np.ones(omega.shape[:-1] + (1,))
    return np.concatenate([omega[..., :L], v[..., 1:L], p[..., :L - 1], one], axis=-1)


def design(omega, p_ref, v, lags: int, segments=None, keep=None):
    """(X, y): rows [omega_k..omega_k-L+1, v_k.., P_ref,k.., 1] and y = omega_k+1 for every k with
    its L delays and its successor inside one segment ((start, stop) ranges; default all), and
    with keep (a bool per sample) only the rows whose k is kept."""
    omega, p_ref, v = (np.asarray(x, float) for x in (omega, p_ref, v))
    xs, ys = [], []
    for a, b in segments or [(0, len(omega))]:
        rows = b - a - lags
        if rows > 0:
            X = np.empty((rows, 3 * lags + 1), order="F")   # written and read by column
            for j, x in enumerate((omega, v, p_ref)):
                for i in range(lags):      # column j L + i: x_k-i for k = a + L - 1 .. b - 2
                    X[:, j * lags + i] = x[a + lags - 1 - i:b - 1 - i]
            X[:, -1] = 1.0
            y = omega[a + lags:b]
            if keep is not None:
                k = np.asarray(keep, bool)[a + lags - 1:b - 1]
                X, y = np.asfortranarray(X[k]), y[k]
            xs.append(X)
            ys.append(y)
    if not xs:
        raise ValueError(f"an ARX fit with {lags} delays needs segments longer than {lags} samples")
    return (xs[0], ys[0]) if len(xs) == 1 else (np.vstack(xs), np.concatenate(ys))


def fit_arx(omega, p_ref, v, lags: int, dt_s: float = 0.1, segments=None, keep=None) -> ArxModel:
    """Least squares of the ARX on the window (columns scaled to unit norm); keep: design()'s."""
    if lags < 1:
        raise ValueError(f"lags must be >= 1, got {lags}")
    X, y = design(omega, p_ref, v, lags, segments, keep)
    if len(y) < X.shape[1]:
        raise ValueError(f"{len(y)} samples for {X.shape[1]} ARX coefficients: window too short")
    scale = np.sqrt(np.maximum(np.einsum("ij,ij->j", X, X), 1e-300))
    Xs = X / scale
    try:   # normal equations on unit-norm columns, one step of iterative refinement: a (3L+1)-square
        # Cholesky instead of an SVD of the window; the SVD where they are too ill-conditioned
        with warnings.catch_warnings():
            warnings.simplefilter("error", LinAlgWarning)
            c = cho_factor(Xs.T @ Xs)
            sol = cho_solve(c, Xs.T @ y)
            sol += cho_solve(c, Xs.T @ (y - Xs @ sol))
    except (np.linalg.LinAlgError, ValueError, LinAlgWarning):
        sol = np.linalg.lstsq(Xs, y, rcond=None)[0]
    res = y - Xs @ sol
    sol = sol / scale
    L = lags
    return ArxModel(L, sol[:L], sol[L:2 * L], sol[2 * L:3 * L], float(sol[-1]), dt_s,
                    float(np.sqrt(np.mean(res ** 2))), len(y))


class RecursiveArx:
    """Sliding-window least squares of the ARX with L delays, O(1) per sample in the window
    length, as RecursiveSdmd is for eq. (20): one Gram of the stacked pair [x_k, omega_k+1]
    (x_k the design row: L omegas, L winds, L P_ref, 1; sdmd.SlidingGram). model()
    solves the normal equations from it (fit_arx's, without the refinement step, which needs
    the samples). The samples enter less the first sample's values, so that the constant
    column is nearly orthogonal to the others and the Gram keeps its digits. With a regime,
    only the pairs whose x_k ends in a sample of that pitch regime enter (fit_arx's keep)."""

    def __init__(self, lags: int, window: int = 6000, dt_s: float = 0.1, regime: str = ""):
        if lags < 1 or window < 3 * lags + 1:
            raise ValueError(f"lags must be >= 1 and the window at least 3 lags + 1 pairs, got {lags}, {window}")
        if regime not in REGIMES:
            raise ValueError(f"unknown pitch regime {regime!r}; known: {list(REGIMES)}")
        self.lags, self.window, self.dt_s, self.regime = int(lags), int(window), dt_s, regime
        self._last_on = None        # the pitch regime of the latest sample
        self._gram = SlidingGram(3 * self.lags + 2, self.window)
        self._w: list = []          # the latest L samples less the reference, newest first
        self._v: list = []
        self._p: list = []
        self._ref = None            # (omega, v, P_ref) of the first sample

    def reset_segment(self) -> None:
        """Break continuity (a gap): delays and pairs start again from the next sample."""
        self._w, self._v, self._p = [], [], []

    def add(self, omega: float, p_ref: float, v: float, pitch_deg: float = float("nan")) -> None:
        if self._ref is None:
            self._ref = (float(omega), float(v), float(p_ref))
        w0, v0, p0 = self._ref
        omega, p_ref, v = float(omega) - w0, float(p_ref) - p0, float(v) - v0
        L = self.lags
        if len(self._w) == L:   # the previous L samples form x_k; this omega is its successor
            if not self.regime or self._last_on == (self.regime == "pitch_on"):
                self._gram.add(np.array(self._w + self._v + self._p + [1.0, omega]))
            else:
                self._gram.skip()
        self._last_on = float(pitch_deg) > PITCH_ACTIVE_DEG   # pitch_regime's rule, for one float
        for ring, x in ((self._w, omega), (self._v, v), (self._p, p_ref)):
            ring.insert(0, x)
            del ring[L:]

    @property
    def n_pairs(self) -> int:
        return self._gram.n_pairs

    def model(self) -> ArxModel:
        """The least-squares ARX of the window's pairs (ValueError if too few)."""
        n = 3 * self.lags + 1
        if self.n_pairs < n:
            raise ValueError(f"{self.n_pairs} pairs for {n} ARX coefficients: window too short")
        F = self._gram.F
        G, c, yy = F[:n, :n], F[:n, n], F[n, n]
        d = np.sqrt(np.maximum(np.diag(G), 1e-300))
        sol = cho_solve(cho_factor(G / np.outer(d, d)), c / d) / d
        L = self.lags
        rss = max(yy - 2.0 * sol @ c + sol @ G @ sol, 0.0)
        a, cv, b = sol[:L], sol[L:2 * L], sol[2 * L:3 * L]
        w0, v0, p0 = self._ref
        d0 = float(sol[-1]) + w0 * (1.0 - a.sum()) - v0 * cv.sum() - p0 * b.sum()   # back to the samples' origin
        return ArxModel(L, a, cv, b, d0, self.dt_s, float(np.sqrt(rss / self.n_pairs)), self.n_pairs,
                        window=self._gram.n_places + L, regime=self.regime)


def _regime_keep(on, sl: slice, lags: int, now):
    """fit_arx's keep for the samples sl: their rows of the regime `now`, or None (all rows)
    without a pitch or with fewer than REGIME_MIN_ROWS such rows."""
    if on is None:
        return None
    keep = on[sl] == now
    return keep if int(np.count_nonzero(keep[lags - 1:-1])) >= REGIME_MIN_ROWS else None


def select_arx(omega, p_ref, v, windows=WINDOW_CANDIDATES, lags=LAG_CANDIDATES,
               holdout_steps: int = HOLDOUT_STEPS, horizon: int = 100, dt_s: float = 0.1,
               pitch_deg=None, for_control: bool = False, inertia_s: float = 0.0,
               omega_min_pu: float = 0.0) -> tuple[ArxModel, dict]:
    """The fitting window and the number of delays by validation on the window's own data: each
    (window, delays) fitted on the `window` samples before the last `holdout_steps` (all of
    them if fewer, so the full history is always a candidate) and scored on those last samples
    (holdout_score). The best is refitted on the latest `window` samples, holdout included.
    With the blade pitch (deg, per sample), every fit takes only the rows of the latest
    sample's pitch regime (_regime_keep). for_control: the best-scoring candidate whose refitted
    model is fit for control (models.unfit_for_control, with the unit's inertia and omega_min if
    given; ValueError if none is).
    Returns the model and {(window, delays): score}."""
    omega, p_ref, v = (np.asarray(x, float) for x in (omega, p_ref, v))
    on = None if pitch_deg is None else pitch_regime(pitch_deg)
    if on is not None and on.shape != omega.shape:
        raise ValueError(f"pitch_deg has {on.shape} samples, omega {omega.shape}")
    now = None if on is None else bool(on[-1])
    n_fit = len(omega) - holdout_steps
    usable = [L for L in lags if holdout_steps > horizon + L - 1]
    if n_fit < 2 * max(lags, default=1) or not usable:
        raise ValueError(f"window of {len(omega)} samples too short to choose the ARX window and delays "
                         f"over a {horizon}-step horizon with a {holdout_steps}-sample holdout")
    sizes = sorted({min(int(wn), n_fit) for wn in windows} | {n_fit})
    scores = {}
    for wn in sizes:
        for L in usable:
            try:
                sl = slice(n_fit - wn, n_fit)
                m = fit_arx(omega[sl], p_ref[sl], v[sl], L, dt_s, keep=_regime_keep(on, sl, L, now))
                scores[(wn, L)] = holdout_score(m, omega[n_fit - L + 1:], p_ref[n_fit - L + 1:],
                                                v[n_fit - L + 1:], horizon)
            except (np.linalg.LinAlgError, ValueError):
                scores[(wn, L)] = np.inf
    ranked = sorted((k for k in scores if np.isfinite(scores[k])), key=scores.get)
    if not ranked:
        raise ValueError("no ARX window and delay count predicts the holdout")
    for wn, L in ranked:
        wn = len(omega) if wn == n_fit else wn
        keep = _regime_keep(on, slice(len(omega) - wn, len(omega)), L, now)
        model = fit_arx(omega[-wn:], p_ref[-wn:], v[-wn:], L, dt_s, keep=keep)
        model.window = wn
        model.regime = regime_name(now) if keep is not None else ""
        if not for_control or not models.unfit_for_control(model, inertia_s, omega_min_pu):
            return model, scores
    bound = ", within what the inertia allows" if inertia_s > 0.0 and omega_min_pu > 0.0 else ""
    raise ValueError(f"none of the {len(ranked)} ARX candidates is fit for control "
                     f"(stable, and slowing the rotor on more P_ref over 10 s{bound})")


def _fit_arx_by_holdout(omega, p_ref, v, dt_s: float = 0.1, pitch_deg=None, for_control: bool = False,
                        observables: str = "paper") -> ArxModel:
    """The registry's "arx": select_arx on the history (its window and delays by holdout, the
    rows of the latest sample's pitch regime given the pitch)."""
    return select_arx(omega, p_ref, v, dt_s=dt_s, pitch_deg=pitch_deg, for_control=for_control)[0]


models.register_fitter("arx", ArxModel, _fit_arx_by_holdout, "ARX",
                       doc="ARX on delays of omega, v and P_ref, window and delays by holdout")
