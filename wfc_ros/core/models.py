"""The models the MPC optimises through: one small interface for every kind, a registry of
kinds (by their model-file format) and of fitters (by name). numpy only; no rclpy.

A model kind is a class with:
- ``FORMAT``: its model-file format name (``to_dict()["format"]``), and ``from_dict(d, where)``;
- ``A``, ``B``, ``dt_s``, ``method``: z_k+1 = A z_k + B [P_ref,k, v_k] with omega_k = z_k[0], the
  form the QP condenses (eq. 26);
- ``history_steps``: how many of the latest samples its state needs, and ``state_key``: units
  whose models share it have their states computed together by the class's
  ``states(models, omega, v, p_before)`` (arrays (units, history_steps) newest first: omega_k..,
  v_k.., and the P_ref applied before step k, P_ref,k-1..); the state estimate is the model's;
- ``predict_many(omega, p_ref, v, starts, u)``: omega_k+1.. from the recorded history up to each
  start k (the model reads the samples its state needs) under inputs u (T, S, 2) = [P_ref, v];
  ``predict_at(omega, p_ref, v, k0, u)`` the same from one start, u (T, 2);
- ``header()``: what a KoopmanModel carries besides A and B (observables, their expressions,
  alpha, delays), and ``from_state_space(A, B, header, dt_s, where)`` to read it back;
- ``regime``: the pitch regime its rows came from ("pitch_on", "pitch_off", or "": all rows);
- ``describe()``: what sets it apart, for logs (e.g. "alpha 0.043", "10 delays");
- ``ONLINE_METHOD``: the identification node's method that refits it online ("" if none).

Everything else (the step response, the for-control check, the holdout score, model files)
is written once here, on that interface. Adding a kind is one module and one entry in
KIND_MODULES (or a register_kind call); a fitter is one register_fitter call.
"""
from __future__ import annotations

import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

# Modules that define and register the built-in kinds and fitters, imported on first use of a
# registry (they import this module, so it cannot import them at the top).
KIND_MODULES = ("wfc_ros.core.sdmd", "wfc_ros.core.arx")

KINDS: dict[str, type] = {}      # format -> model class
FITTERS: dict[str, "Fitter"] = {}

# A model whose A has an eigenvalue beyond this is noise-fitted: the plant is stable, and a
# 100-step growth rho^100 above ~1.6 is not.
RHO_MAX = 1.005
CONTROL_HORIZON_S = 10.0         # the MPC's horizon (paper IV.A): more P_ref must slow the rotor over it


@dataclass(frozen=True)
class Fitter:
    """A batch fit by name: fit(omega, p_ref, v, dt_s, pitch_deg=None, for_control=False,
    observables="paper") -> a model of ``kind`` (ValueError if the data cannot give one).
    when_unfit: what the pre-run models do with a fit that models.unfit_for_control refuses:
    "fallback" (the paper fitter's model instead, warned), "warn" (used, warned) or "use"."""
    name: str
    kind: type
    fit: Callable
    title: str
    when_unfit: str = "fallback"
    doc: str = ""


def register_kind(cls: type) -> type:
    KINDS[cls.FORMAT] = cls
    return cls


def register_fitter(name: str, kind: type, fit: Callable, title: str, when_unfit: str = "fallback",
                    doc: str = "") -> Fitter:
    if when_unfit not in ("fallback", "warn", "use"):
        raise ValueError(f"when_unfit must be fallback, warn or use, got {when_unfit!r}")
    FITTERS[name] = f = Fitter(name, kind, fit, title, when_unfit, doc)
    return f


def _registered() -> None:
    for mod in KIND_MODULES:
        importlib.import_module(mod)


def fitter(name: str) -> Fitter:
    _registered()
    try:
        return FITTERS[name]
    except KeyError:
        raise ValueError(f"unknown fit method {name!r}; known: {sorted(FITTERS)}") from None


def fitter_names() -> tuple:
    _registered()
    return tuple(FITTERS)


def kind_of_method(method: str) -> type:
    """The model kind a fit method makes (what a KoopmanModel's ``method`` says)."""
    return fitter(method or "paper").kind


# -- model files -------------------------------------------------------------------------
def model_from_dict(d, where: str = "<model>"):
    _registered()
    fmt = d.get("format") if isinstance(d, dict) else None
    if fmt not in KINDS:
        raise ValueError(f"{where}: not a wfc_ros model (format {fmt!r}; known: {sorted(KINDS)})")
    return KINDS[fmt].from_dict(d, where)


def load_model(path):
    """A model file of any registered kind."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read model: {exc}") from None
    return model_from_dict(d, str(path))


def save_model(model, path) -> None:
    Path(path).write_text(json.dumps(model.to_dict(), indent=1))


# -- on the interface ------------------------------------------------------------------------
def spectral_radius(model) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(model.A))))


def step_response(model, steps: int) -> np.ndarray:
    """delta omega over `steps` for a unit P_ref step from step 0 on (per pu): the same from any
    state, since the model is linear in its state."""
    A, b = model.A, model.B[:, 0]
    dz = np.zeros(A.shape[0])
    out = np.empty(steps)
    for k in range(steps):
        dz = A @ dz + b
        out[k] = dz[0]
    return out


def response_at(model, seconds: float = CONTROL_HORIZON_S) -> float:
    """delta omega per pu of P_ref `seconds` after a step."""
    return float(step_response(model, int(round(seconds / model.dt_s)))[-1])


INITIAL_RESPONSE_S = 0.5   # before a speed or pitch loop acts, more P_ref slows every rotor


def response_bound_pu(t_s, inertia_s: float, omega_min_pu: float):
    """The most a rotor's speed can move in t seconds per pu of P_ref step [pu/pu]. The linearised
    rotor (eq. 3 with the shaft stiff): 2 H omega d(delta omega)/dt = (dP_m/d omega) delta omega -
    delta P_e, P_e following P_ref (eq. 8). Without the aerodynamic term its response is
    t / (2 H omega); an aerodynamic feedback whose time constant 2 H omega / (dP_m/d omega) is no
    shorter than the horizon multiplies that by at most e over it. At omega_min, the slowest
    allowed rotor, the bound is e t / (2 H omega_min). (Table I's plants reach at most 0.39 of it
    at 10 s: docs/mpc.md.)"""
    return np.e * np.asarray(t_s, float) / (2.0 * inertia_s * omega_min_pu)


def unfit_for_control(model, inertia_s: float = 0.0, omega_min_pu: float = 0.0, rho_max: float = RHO_MAX) -> str:
    """Why the MPC should not optimise through a model, '' if nothing:
    - A and B finite, and A strictly stable (spectral radius <= rho_max, RHO_MAX by default);
    - more P_ref slows the rotor at once (its response after INITIAL_RESPONSE_S below zero:
      the inertia acts before any speed or pitch loop) and over the 10 s horizon (a pitched
      unit whose own 10 s response is about zero may then have no model: it gets its droop
      share);
    - given the unit's inertia H (turbine and generator, s) and omega_min, the response stays
      within response_bound_pu at every step of the horizon."""
    if not (np.isfinite(model.A).all() and np.isfinite(model.B).all()):
        return "non-finite A or B"
    why = []
    rho = spectral_radius(model)
    if not rho <= rho_max:
        why.append(f"spectral radius {rho:.6g} > {rho_max:g}")
    steps = int(round(CONTROL_HORIZON_S / model.dt_s))
    r = step_response(model, steps)
    k0 = max(int(round(INITIAL_RESPONSE_S / model.dt_s)), 1) - 1
    if not r[k0] < 0.0:
        why.append(f"{INITIAL_RESPONSE_S:g} s response to more P_ref is {r[k0]:+.3g} pu/pu (it does not slow the rotor)")
    if not r[-1] < 0.0:
        why.append(f"10 s response to more P_ref is {r[-1]:+.3g} pu/pu (it does not slow the rotor)")
    if inertia_s > 0.0 and omega_min_pu > 0.0:
        ratio = np.abs(r) / response_bound_pu(np.arange(1, steps + 1) * model.dt_s, inertia_s, omega_min_pu)
        k = int(np.argmax(ratio))
        if ratio[k] > 1.0:
            why.append(f"response {r[k]:+.3g} pu/pu after {(k + 1) * model.dt_s:g} s is beyond what the inertia allows "
                       f"({response_bound_pu((k + 1) * model.dt_s, inertia_s, omega_min_pu):.3g} pu/pu, H {inertia_s:g} s)")
    return "; ".join(why)


def holdout_starts(model, n: int, horizon: int, stride: int) -> np.ndarray:
    """Prediction starts every `stride` samples of n, after the samples the model's state needs."""
    starts = np.arange(model.history_steps - 1, n - horizon, stride)
    if not starts.size:
        raise ValueError(f"holdout needs more than {horizon + model.history_steps - 1} samples, got {n}")
    return starts


def holdout_score(model, omega, p_ref, v, horizon: int = 100, stride: int = 25) -> float:
    """Mean eq.-(30) RMSE of horizon-step predictions started every `stride` samples, with the
    recorded inputs; a prediction that diverges (non-finite) scores inf."""
    omega, p_ref, v = (np.asarray(a, float) for a in (omega, p_ref, v))
    starts = holdout_starts(model, len(omega), horizon, stride)
    fut = starts[None, :] + np.arange(horizon)[:, None]                       # (T, S)
    with np.errstate(all="ignore"):
        pred = model.predict_many(omega, p_ref, v, starts, np.stack([p_ref[fut], v[fut]], axis=-1))
        sq = np.zeros(starts.size)
        for k in range(horizon):   # summed step by step, as the iteration produces them
            sq += (pred[k] - omega[starts + k + 1]) ** 2
        errs = np.sqrt(sq)
    return float(np.mean(np.where(np.isfinite(errs), errs, np.inf)))


def persistence_score(omega, horizon: int = 100, stride: int = 25) -> float:
    """holdout_score of holding the last omega, over a one-sample model's starts: the reference
    a model's skill is measured against (skill = 1 - holdout_score / persistence_score)."""
    omega = np.asarray(omega, float)
    starts = np.arange(0, len(omega) - horizon, stride)
    if not starts.size:
        raise ValueError(f"persistence needs more than {horizon} samples, got {len(omega)}")
    steps = omega[starts[:, None] + np.arange(1, horizon + 1)] - omega[starts][:, None]
    return float(np.mean(np.sqrt(np.sum(steps ** 2, axis=1))))


def history_windows(omega, p_ref, v, starts, depth: int):
    """(omega, v, P_ref before) at each start, newest first, `depth` deep: what states() takes,
    from a recorded series (starts >= depth - 1)."""
    back = np.asarray(starts)[:, None] - np.arange(depth)[None, :]           # (S, depth)
    return omega[back], v[back], p_ref[back - 1]


class MeasurementHistory:
    """The latest samples of every unit, newest first: omega_k.., v_k.. and the P_ref applied
    before each step. The models' states are computed from it (their ``states``); it starts held
    at its first sample, and starts again (held) when the depth it must keep changes."""

    def __init__(self):
        self.depth = 0
        self.omega = self.v = self.p_before = None

    def push(self, omega, v, p_before, depth: int) -> None:
        new = [np.asarray(x, float) for x in (omega, v, p_before)]
        if depth < 1 or not all(np.isfinite(x).all() for x in new):
            return
        if self.omega is None or self.depth != depth or self.omega.shape[0] != new[0].shape[0]:
            self.depth = depth
            self.omega, self.v, self.p_before = (np.repeat(x[:, None], depth, axis=1) for x in new)
            return
        for x, n in zip((self.omega, self.v, self.p_before), new):
            x[:, 1:] = x[:, :-1].copy()
            x[:, 0] = n
