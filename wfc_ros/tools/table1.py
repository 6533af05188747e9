"""Table I of the paper: 10 s rotor-speed prediction of SDMD against EDMD-101.

Per scenario: a Weibull mean wind, a turbulence intensity, and a dispatch-like P_ref
history drive one GE 1.5 MW DFIG of the plant simulator (sim_nodes.dfig) under central
control for 10 min + 10 s. Each method is fitted on the first 6000 samples and predicts
the next 100 with the known future inputs; eq. (30) and the per-step RMS are reported.

Dispatch model (our choice; the paper shows its history in Fig. 7 without saying how it
was made): the unit follows the MPPT order of its own speed controller (GE's torque loop by
default, TurbineArray.p_mppt), curtailed by set-points held 2-6 min (40 % of the time,
0.4-1.0 pu), plus its droop response -K_df * delta_f to a grid frequency made of
Ornstein-Uhlenbeck noise (sigma 0.03 Hz, 20 s) and load events of 0.1-0.4 Hz every 1-4 min.
"""
from __future__ import annotations

import copy
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from sim_nodes.dfig import MODE_CENTRAL, DfigParams, TurbineArray
from sim_nodes.wind import kaimal_series, turbulence_sigma_mps
from wfc_ros.core.arx import PITCH_ACTIVE_DEG, fit_arx, pitch_regime, select_arx
from wfc_ros.core.edmd import N_CENTERS, fit_edmd
from wfc_ros.core.sdmd import MULTISTEP_STRIDE, N_LIFT, choose_alpha, eq30_rmse, fit, refine_multistep

PAPER_TABLE1 = {"sdmd": {"dim": 5, "rmse_pu": 0.082}, "edmd": {"dim": 101, "rmse_pu": 0.819}}

HISTORY_STEPS = 6000     # 10 min at 0.1 s
HORIZON_STEPS = 100      # 10 s
# The plant has no cut-in/cut-out logic and a 0.1 pu minimum power order, which exceeds the
# aerodynamic power below about 5.5 m/s: Weibull draws are truncated to [6, 20] m/s.
WIND_MEAN_RANGE_MPS = (6.0, 20.0)
# Default turbulence: around the I_ref 0.027 calibrated on Table II's MPPT gamma (issue 2).
TURBULENCE_RANGE = (0.02, 0.035)


@dataclass
class Scenarios:
    wind_mean_mps: np.ndarray   # (n,)
    turbulence_ref: np.ndarray  # (n,)
    v_mps: np.ndarray           # (steps, n)
    dp_pu: np.ndarray           # (steps, n) droop response to the synthetic frequency
    cap_pu: np.ndarray          # (steps, n) curtailment set-point


def dispatch_profile(rng: np.random.Generator, steps: int, dt_s: float = 0.1,
                     kdf_pu_per_hz: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """(droop offset dp, curtailment cap) per step, the dispatch model of this module's doc."""
    t = np.arange(steps) * dt_s
    tau_s, sigma_hz = 20.0, 0.03
    a = np.exp(-dt_s / tau_s)
    noise = sigma_hz * np.sqrt(1 - a * a) * rng.standard_normal(steps)
    df = np.empty(steps)
    x = 0.0
    for k in range(steps):
        x = a * x + noise[k]
        df[k] = x
    te = rng.uniform(0.0, 120.0)
    while te < t[-1]:
        depth = rng.uniform(0.1, 0.4) * rng.choice((-1.0, 1.0))
        m = t >= te
        s = t[m] - te
        df[m] -= depth * (1 - np.exp(-s / 1.5)) * np.exp(-s / 25.0)
        te += rng.uniform(60.0, 240.0)
    cap = np.ones(steps)
    te = 0.0
    while te < t[-1]:
        c = 1.0 if rng.random() < 0.6 else rng.uniform(0.4, 1.0)
        cap[t >= te] = c
        te += rng.uniform(120.0, 360.0)
    return -kdf_pu_per_hz * df, cap


DITHER_HOLD_S = (0.5, 3.0)   # --dither-pu: each level of the square wave held this long, at random


def dither(rng: np.random.Generator, steps: int, amplitude_pu: float, dt_s: float = 0.1) -> np.ndarray:
    """A +/- amplitude square wave, each level held DITHER_HOLD_S at random: a P_ref excitation
    that does not follow omega, as an identification experiment would add."""
    out = np.empty(steps)
    k, level = 0, amplitude_pu
    lo, hi = (int(round(h / dt_s)) for h in DITHER_HOLD_S)
    while k < steps:
        n = int(rng.integers(lo, hi + 1))
        out[k:k + n] = level
        level, k = -level, k + n
    return out


def draw_scenarios(n: int, seed: int, steps: int = HISTORY_STEPS + HORIZON_STEPS, dt_s: float = 0.1,
                   turbulence=TURBULENCE_RANGE, weibull_scale_mps: float = 9.6,
                   weibull_shape: float = 2.0, kdf_pu_per_hz: float = 0.25,
                   dither_pu: float = 0.0) -> Scenarios:
    rng = np.random.default_rng(seed)
    means = []
    while len(means) < n:
        m = weibull_scale_mps * rng.weibull(weibull_shape)
        if WIND_MEAN_RANGE_MPS[0] <= m <= WIND_MEAN_RANGE_MPS[1]:
            means.append(m)
    means = np.array(means)
    irefs = rng.uniform(turbulence[0], turbulence[1], n)
    v = np.empty((steps, n))
    dp = np.empty((steps, n))
    cap = np.ones((steps, n))
    for j in range(n):
        v[:, j] = means[j] + kaimal_series(rng, steps, dt_s, means[j],
                                           turbulence_sigma_mps(means[j], irefs[j]), 80.0)
        dp[:, j], cap[:, j] = dispatch_profile(rng, steps, dt_s, kdf_pu_per_hz)
    if dither_pu > 0.0:   # its own stream: the scenarios themselves stay those of the seed
        drng = np.random.default_rng([seed, 1])
        h = min(HISTORY_STEPS, steps)
        for j in range(n):
            dp[:h, j] += dither(drng, h, dither_pu, dt_s)
    return Scenarios(means, irefs, np.maximum(v, 3.0), dp, cap)


def simulate(sc: Scenarios, params: DfigParams | None = None):
    """All scenarios at once as independent units: (omega_r, P_ref), each (steps, n)."""
    return simulate_dispatch(params or DfigParams(), sc.v_mps, sc.dp_pu, sc.cap_pu)


def simulate_dispatch(p: DfigParams, v_mps, dp_pu, cap_pu, dt_s: float = 0.1, state_at=None, record=None):
    """Units under central control with P_ref = min(P_MPPT, cap) + dp, P_MPPT the order of the
    unit's own speed controller (its deloaded order when it holds a reserve), from the steady
    state of the first wind sample; returns (omega_r, P_ref), each (steps, units). The P_ref is
    a dispatcher's set-point, held over each step (central_order hold), so the recorded input
    is the applied order. With state_at a step, also the simulator's state before that step;
    with a list of steps, a dict of them. record: a dict whose keys name TurbineArray
    attributes (theta, p_deload, ...), filled with their value before each step (steps, units)."""
    steps, n = v_mps.shape
    arr = TurbineArray(replace(p, central_order="hold"), n)
    arr.set_step(dt_s)
    arr.init_steady_state(v_mps[0])
    omega = np.empty((steps, n))
    p_ref = np.empty((steps, n))
    mode = np.full(n, MODE_CENTRAL)
    zero = np.zeros(n)
    wanted = {state_at} if isinstance(state_at, (int, np.integer)) else set(state_at or ())
    states = {}
    if record is not None:
        for name in record:
            record[name] = np.empty((steps, n))
    for k in range(steps):
        if k in wanted:
            states[k] = copy.deepcopy(arr)
        for name in record or ():
            record[name][k] = getattr(arr, name)
        base = arr.p_deload if p.reserve_pu > 0.0 else arr.p_mppt()
        pr = np.clip(np.minimum(base, cap_pu[k]) + dp_pu[k],
                     p.p_min_pu, p.p_max_pu)
        omega[k] = arr.omega_r
        p_ref[k] = pr
        arr.integrate(v_mps[k], mode, pr, zero)
    if state_at is None:
        return omega, p_ref
    return omega, p_ref, (states[state_at] if isinstance(state_at, (int, np.integer)) else states)


GAIN_STEP_PU = 0.05                  # the P_ref step of the gain test
GAIN_CHECK_S = (1.0, 5.0, 10.0)      # gain_error at these times after the step
GAIN_MIN_RESPONSE_PU = 1e-4          # a plant response below this (pitch holds the speed) is not scored


def plant_step_response(state, v_mps, p_ref_pu, dp_pu) -> np.ndarray:
    """The plant's own delta omega (horizon, units) when P_ref is moved by dp from the state's
    instant on: two copies of the simulator, one with the recorded P_ref and one with it moved."""
    return plant_step_responses([(state, v_mps, p_ref_pu, dp_pu)])[0]


def plant_step_responses(cases) -> list:
    """plant_step_response of every (state, v_mps, p_ref_pu, dp_pu) of one horizon, the copies of
    every case integrated as one array (TurbineArray.stacked)."""
    arrays, v, p = [], [], []
    for state, v_mps, p_ref_pu, dp_pu in cases:
        for shift in (0.0, 1.0):
            arrays.append(state)
            v.append(v_mps)
            p.append(p_ref_pu + shift * dp_pu)
    arr = TurbineArray.stacked(arrays)
    v, p = np.concatenate(v, axis=1), np.concatenate(p, axis=1)
    mode, zero = np.full(arr.n, MODE_CENTRAL), np.zeros(arr.n)
    w = np.empty(p.shape)
    for k in range(len(p)):
        arr.integrate(v[k], mode, p[k], zero)
        w[k] = arr.omega_r
    out, i = [], 0
    for state, *_ in cases:
        n = state.n
        out.append(w[:, i + n:i + 2 * n] - w[:, i:i + n])
        i += 2 * n
    return out


def gain_step_pu(p_ref_pu, p_max_pu: float) -> np.ndarray:
    """The gain test's P_ref step per unit over a horizon of recorded P_ref (horizon, units): up,
    unless that would pass p_max."""
    return np.where(np.max(p_ref_pu, axis=0) + GAIN_STEP_PU <= p_max_pu, GAIN_STEP_PU, -GAIN_STEP_PU)


# The window peer: the plant's own step response, measured every 30 s of the fitting window.
# A lift-once linear model answers a P_ref step with one curve, C sum A^k B dp, whatever the
# state, so the best such a model can know from its window is the window's mean response.
GAIN_WINDOW_SPACING_STEPS = 300
GAIN_WINDOW_MINUTES = (10, 2)


def gain_window_points(history: int = HISTORY_STEPS, horizon: int = HORIZON_STEPS,
                       spacing: int = GAIN_WINDOW_SPACING_STEPS) -> list:
    """Steps of the history at which the window peer tests the plant, latest first: every
    spacing before the gain test's own step, each test's horizon inside the history."""
    k0 = history - 1
    return [k for k in range(k0 - spacing, -1, -spacing) if k + horizon <= history]


def window_gain_errors(point_dw: dict, point_dp: dict, plant_dw, dp_pu, k0: int,
                       minutes=GAIN_WINDOW_MINUTES, dt_s: float = 0.1, point_on=None, on_k0=None) -> list:
    """Per unit and window length, the gain error of the window's mean plant response per pu
    of step (the tests within the last `minutes` before k0), scaled to the gain test's step,
    against the plant's response at k0. point_dw: step -> (horizon, units); point_dp: step ->
    (units,). Also the spread of the plant's own responses over the window (std / |mean|).
    With the pitch regime at each test (point_on: step -> (units,) bool) and at k0 (on_k0),
    also "<m>min_same_pitch": the mean of the window's tests in k0's regime only (None if none)."""
    plant_dw = np.asarray(plant_dw, float)
    out = []
    for j in range(plant_dw.shape[1]):
        row = {}
        for m in minutes:
            ks = [k for k in point_dw if k0 - k <= m * 60.0 / dt_s]
            per_pu = np.array([point_dw[k][:, j] / point_dp[k][j] for k in ks])
            if point_on is not None:   # one regime's curve: what a regime-wise linear model can know
                same = np.array([point_on[k][j] == on_k0[j] for k in ks], bool)
                row[f"{m}min_same_pitch"] = (gain_errors(per_pu[same].mean(axis=0) * dp_pu[j], plant_dw[:, j], dt_s)
                                             if same.any() else dict.fromkeys((f"{t:g}s" for t in GAIN_CHECK_S)))
                row[f"{m}min_same_pitch"]["tests"] = int(same.sum())
            mean = per_pu.mean(axis=0)
            row[f"{m}min"] = gain_errors(mean * dp_pu[j], plant_dw[:, j], dt_s)
            row[f"{m}min"]["spread"] = {f"{t:g}s": float(np.std(per_pu[:, int(round(t / dt_s)) - 1])
                                                          / max(abs(mean[int(round(t / dt_s)) - 1]), 1e-12))
                                        for t in GAIN_CHECK_S}
            row[f"{m}min"]["tests"] = len(ks)
        out.append(row)
    return out


def gain_error_stats(errors) -> dict:
    """{mean, median, n} of the scored gain errors of one horizon (None: not scored)."""
    g = np.array([e for e in errors if e is not None], float)
    return {"mean": float(np.mean(g)) if g.size else None,
            "median": float(np.median(g)) if g.size else None, "n": int(g.size)}


def by_pitch(errors, pitch_on) -> dict:
    """{pitch_off, pitch_on: {1s, 5s, 10s: gain_error_stats}} of per-scenario gain errors
    ({1s, 5s, 10s: error}), split by the pitch loop at each scenario's test step."""
    errors = list(errors)
    return {regime: {f"{t:g}s": gain_error_stats(e[f"{t:g}s"] for e, o in zip(errors, pitch_on) if o == on)
                     for t in GAIN_CHECK_S} for regime, on in (("pitch_off", False), ("pitch_on", True))}


def summarise_window_gain(rows: list, minutes=GAIN_WINDOW_MINUTES, dt_s: float = 0.1, pitch_on=None) -> dict:
    """Mean and median over scenarios of window_gain_errors' rows; with pitch_on (a bool per
    scenario), also split by the pitch loop at the test's step."""
    out = {"spacing_s": GAIN_WINDOW_SPACING_STEPS * dt_s}
    for m in minutes:
        key = f"{m}min"
        s = {"tests": rows[0][key]["tests"], "spread_median": {}}
        for t in GAIN_CHECK_S:
            tk = f"{t:g}s"
            s[tk] = gain_error_stats(r[key][tk] for r in rows)
            s["spread_median"][tk] = float(np.median([r[key]["spread"][tk] for r in rows]))
        if pitch_on is not None:
            for name, k in (("by_pitch", key), ("same_pitch_by_pitch", f"{key}_same_pitch")):
                if k in rows[0]:
                    s[name] = by_pitch((r[k] for r in rows), pitch_on)
        out[key] = s
    return out


def predict_from(model, w, p, v, k0, u, relift: bool = False) -> np.ndarray:
    """model's omega_k0+1.. for inputs u (T, 2) from step k0 of the recorded (w, p, v), from the
    state the model reads there (a lift of omega_k0 and v_k0; an ARX's delays before k0)."""
    return model.predict_at(w, p, v, k0, u, relift)


def model_step_response(model, w, p, v, k0, u, dp) -> np.ndarray:
    """The model's delta omega over the horizon for the same P_ref step from step k0 (its
    prediction with the moved P_ref less its prediction with the recorded one)."""
    moved = np.array(u, float)
    moved[:, 0] += dp
    with np.errstate(all="ignore"):
        return predict_from(model, w, p, v, k0, moved) - predict_from(model, w, p, v, k0, u)


def gain_errors(model_dw, plant_dw, dt_s: float = 0.1) -> dict:
    """|model - plant| / |plant| of delta omega at GAIN_CHECK_S (None where the plant barely
    moves: below GAIN_MIN_RESPONSE_PU)."""
    out = {}
    for t in GAIN_CHECK_S:
        k = int(round(t / dt_s)) - 1
        ref = float(plant_dw[k])
        out[f"{t:g}s"] = (abs(float(model_dw[k]) - ref) / abs(ref)
                          if abs(ref) >= GAIN_MIN_RESPONSE_PU and np.isfinite(model_dw[k]) else None)
    return out


METHODS = ("sdmd", "sdmd_inverse", "edmd", "sdmd_multistep", "arx")


def _fit_methods(w, p, v, pitch_deg=None) -> tuple[dict, dict]:
    """Every method fitted on one window (SDMD's alpha by holdout on it; the ARX on the rows of
    the latest sample's pitch regime, given the pitch); and, for the SDMD sets, whether alpha
    had a strictly stable candidate."""
    models, stable = {}, {}
    for name, obs in (("sdmd", "paper"), ("sdmd_inverse", "inverse")):
        alpha, stable[name] = choose_alpha(w, p, v, obs)   # no stable candidate: the best unstable one, counted
        models[name] = fit(w, p, v, obs, alpha)
    models["edmd"] = fit_edmd(w, p, v)
    try:  # eq. (16)'s lift and alpha, A and B by the multi-step fit from eq. (20)'s solution
        models["sdmd_multistep"] = refine_multistep(models["sdmd"], w, p, v)
    except ValueError:  # too short, or eq. (20) diverges: the least-squares model stands
        models["sdmd_multistep"] = models["sdmd"]
    models["arx"] = select_arx(w, p, v, pitch_deg=pitch_deg)[0]   # window and delays by holdout on the latest 30 s
    return models, stable


def evaluate_one(w, p, v, history=HISTORY_STEPS, horizon=HORIZON_STEPS, plant_dw=None, dp_pu=None,
                 pitch_deg=None) -> dict:
    """Fit every method on [0, history) and predict [history, history + horizon); with the
    plant's step response (plant_dw for a P_ref step dp_pu from step history - 1 on), each
    method's gain error too. pitch_deg: the blade pitch per sample (the ARX's regime)."""
    k0 = history - 1
    u = np.column_stack([p[k0:k0 + horizon], v[k0:k0 + horizon]])
    true = w[history:history + horizon]
    out = {}
    models, stable = _fit_methods(w[:history], p[:history], v[:history],
                                  None if pitch_deg is None else pitch_deg[:history])
    for name in METHODS:
        m = models[name]
        res = {}
        for mode, relift in (("lift_once", False), ("relift", True)):
            with np.errstate(all="ignore"):
                pred = predict_from(m, w, p, v, k0, u, relift)
            e = eq30_rmse(pred, true)
            res[mode] = e if np.isfinite(e) else float("inf")
        if plant_dw is not None:
            res["gain_error"] = gain_errors(model_step_response(m, w, p, v, k0, u, dp_pu), plant_dw)
        res["alpha"] = m.alpha if name in ("sdmd", "sdmd_inverse", "sdmd_multistep") else None
        res["spectral_radius"] = m.spectral_radius
        if name == "arx":
            res["lags"], res["window_steps"], res["regime"] = m.lags, m.window, m.regime
        if name in stable:
            res["stable_candidate"] = stable[name]
        out[name] = res
    out["persistence"] = {"lift_once": eq30_rmse(np.full(horizon, w[k0]), true)}
    if pitch_deg is not None:   # the pitch loop at the gain test's step: holding the speed or not
        out["pitch_on"] = bool(pitch_regime(pitch_deg[k0]))
    return out


def skill_stats(errors, holds) -> dict:
    """Mean and median of 1 - RMSE / RMSE of holding omega, scenario by scenario."""
    skill = 1.0 - np.asarray(errors, float) / np.asarray(holds, float)
    return {"mean": float(skill.mean()) if np.all(np.isfinite(skill)) else float("-inf"),
            "median": float(np.median(skill))}


def _skill_and_rmse(errors, holds) -> dict:
    e = np.asarray(errors, float)
    return {"mean_rmse_pu": float(e.mean()) if np.all(np.isfinite(e)) else float("inf"),
            "skill_vs_persistence": skill_stats(e, holds), "n": int(e.size)}


def _predict_rmse(m, w, p, v, k0, horizon=HORIZON_STEPS) -> float:
    u = np.column_stack([p[k0:k0 + horizon], v[k0:k0 + horizon]])
    with np.errstate(all="ignore"):
        e = eq30_rmse(predict_from(m, w, p, v, k0, u), w[k0 + 1:k0 + 1 + horizon])
    return e if np.isfinite(e) else float("inf")


DATA_MINUTES = (1, 2, 10)            # data_efficiency: history lengths
EXTRAPOLATION_BANDS_MPS = ((6.0, 10.0), (10.0, 14.0))   # extrapolation: train on one, test on the other
EXTRAPOLATION_MAX_SCENARIOS = 15     # per band, for the pooled fit


def _shorter_history_errors(args) -> dict:
    """{minutes: {method: RMSE}} of one scenario's models fitted on its last 1 and 2 min."""
    w, p, v, horizon, pitch = args
    k0 = HISTORY_STEPS - 1
    out = {}
    for minutes in DATA_MINUTES:
        n = int(minutes * 600)
        if n < HISTORY_STEPS:
            a, b = HISTORY_STEPS - n, HISTORY_STEPS
            models, _ = _fit_methods(w[a:b], p[a:b], v[a:b], None if pitch is None else pitch[a:b])
            out[minutes] = {name: _predict_rmse(models[name], w, p, v, k0, horizon) for name in METHODS}
    return out


def data_efficiency(w, p, v, rows, horizon=HORIZON_STEPS, pool=None, pitch=None) -> dict:
    """Per method and history length: each scenario's model fitted on the last 1, 2 or 10 min
    before the prediction (alpha by holdout on that shorter window), scored on the same horizon."""
    tasks = [(w[:, j], p[:, j], v[:, j], horizon, None if pitch is None else pitch[:, j]) for j in range(w.shape[1])]
    shorter = list(pool.map(_shorter_history_errors, tasks, chunksize=4) if pool else map(_shorter_history_errors, tasks))
    out = {m: {} for m in METHODS}
    holds = [r["persistence"]["lift_once"] for r in rows]
    for minutes in DATA_MINUTES:
        for name in METHODS:
            if int(minutes * 600) == HISTORY_STEPS:   # the table's own window: already scored
                errs = [r[name]["lift_once"] for r in rows]
            else:
                errs = [sh[minutes][name] for sh in shorter]
            out[name][f"{minutes}min"] = _skill_and_rmse(errs, holds)
    return out


def extrapolation(w, p, v, rows, means, horizon=HORIZON_STEPS) -> dict:
    """Per method: one model fitted on the histories of the scenarios in one mean-wind band
    (joined, no pair across two; SDMD's alpha the median of those scenarios' own choices),
    scored on the scenarios of the other band: low_to_high and high_to_low."""
    k0 = HISTORY_STEPS - 1
    bands = [np.nonzero((means >= lo) & (means < hi))[0][:EXTRAPOLATION_MAX_SCENARIOS]
             for lo, hi in EXTRAPOLATION_BANDS_MPS]
    out = {m: {} for m in METHODS}
    for key, train, test in (("low_to_high", bands[0], bands[1]), ("high_to_low", bands[1], bands[0])):
        if not len(train) or not len(test):
            for m in METHODS:
                out[m][key] = None
            continue
        cat = lambda a: np.concatenate([a[:HISTORY_STEPS, j] for j in train])  # noqa: E731
        wj, pj, vj = cat(w), cat(p), cat(v)
        segs = [(i * HISTORY_STEPS, (i + 1) * HISTORY_STEPS) for i in range(len(train))]
        models = {}
        for name, obs in (("sdmd", "paper"), ("sdmd_inverse", "inverse")):
            alpha = float(np.median([rows[j][name]["alpha"] for j in train]))
            models[name] = fit(wj, pj, vj, obs, alpha, segments=segs)
        try:
            # as many starts as one window's (the pooled fit would cost len(train) times more)
            models["sdmd_multistep"] = refine_multistep(models["sdmd"], wj, pj, vj, segments=segs,
                                                        stride=MULTISTEP_STRIDE * len(train))
        except ValueError:
            models["sdmd_multistep"] = models["sdmd"]
        models["edmd"] = fit_edmd(wj, pj, vj, breaks=[e - 1 for _, e in segs[:-1]])
        models["arx"] = fit_arx(wj, pj, vj, int(np.median([rows[j]["arx"]["lags"] for j in train])),
                                segments=segs)
        holds = [rows[j]["persistence"]["lift_once"] for j in test]
        for name, m in models.items():
            out[name][key] = _skill_and_rmse([_predict_rmse(m, w[:, j], p[:, j], v[:, j], k0, horizon)
                                              for j in test], holds)
            out[name][key]["train_scenarios"], out[name][key]["test_scenarios"] = len(train), len(test)
    return out


def summarise(per_scenario: list, horizon=HORIZON_STEPS) -> dict:
    dims = {"sdmd": N_LIFT, "sdmd_inverse": N_LIFT, "sdmd_multistep": N_LIFT, "edmd": N_CENTERS + 1, "persistence": 1}
    summary = {}
    for name in (*METHODS, "persistence"):
        if name == "arx":   # its state: L omegas and L - 1 delays of each input, chosen per window
            lags = np.array([r[name]["lags"] for r in per_scenario])
            wins = np.array([r[name]["window_steps"] for r in per_scenario])
            s = {"dim": int(3 * np.median(lags) - 2),
                 "lags": {str(L): int(np.sum(lags == L)) for L in sorted(set(lags.tolist()))},
                 "window_steps": {str(x): int(np.sum(wins == x)) for x in sorted(set(wins.tolist()))}}
        else:
            s = {"dim": dims[name]}
        for mode in ("lift_once", "relift"):
            if mode not in per_scenario[0][name]:
                continue
            e = np.array([r[name][mode] for r in per_scenario])
            fin = e[np.isfinite(e)]
            s[mode] = {"mean_rmse_pu": float(e.mean()) if fin.size == e.size else float("inf"),
                       "median_rmse_pu": float(np.median(e)),
                       "mean_step_rms_pu": float(np.mean(e / np.sqrt(horizon))),
                       "p90_rmse_pu": float(np.percentile(e, 90)),
                       "diverged": int(e.size - fin.size)}
        if name != "persistence":
            # the control questions: better than holding omega? the right answer to a P_ref move?
            hold = np.array([r["persistence"]["lift_once"] for r in per_scenario])
            e = np.array([r[name]["lift_once"] for r in per_scenario])
            s["skill_vs_persistence"] = {**skill_stats(e, hold), "of": "lift_once"}
            if "gain_error" in per_scenario[0][name]:
                s["gain_error"] = {}
                for t in GAIN_CHECK_S:
                    s["gain_error"][f"{t:g}s"] = gain_error_stats(r[name]["gain_error"][f"{t:g}s"]
                                                                  for r in per_scenario)
                if "pitch_on" in per_scenario[0]:   # split by the pitch loop at the test's step
                    s["gain_error_by_pitch"] = by_pitch((r[name]["gain_error"] for r in per_scenario),
                                                        [r["pitch_on"] for r in per_scenario])
        summary[name] = s
    return summary


def _evaluate_scenario(args) -> dict:
    w, p, v, plant_dw, dp, mean, iref, pitch = args
    r = evaluate_one(w, p, v, plant_dw=plant_dw, dp_pu=dp, pitch_deg=pitch)
    r["wind_mean_mps"], r["turbulence_ref"] = mean, iref
    return r


def _one_blas_thread():
    threadpool_limits(1)


def run_table1(n: int = 100, seed: int = 1, turbulence=TURBULENCE_RANGE, progress=None, jobs: int = 1,
               turbine_model: str = "ge_1.5mw", dither_pu: float = 0.0, speed_control: str | None = None,
               analyses: bool = True) -> dict:
    """Table I on n scenarios of one unit of the make; speed_control: its MPPT speed controller
    (None: the make's default; for the GE 1.5 MW static is the paper's Section II law).
    analyses: also the data-efficiency and extrapolation analyses (about half the time)."""
    # BLAS on one thread, here and in every worker: the multi-step fit's Levenberg-Marquardt
    # path follows the last bits of its products, which a threaded BLAS splits by core count.
    # So the table is the same whatever --jobs and the machine (and the workers do not
    # oversubscribe the cores).
    with threadpool_limits(1):
        return _run_table1(n, seed, turbulence, progress, jobs, turbine_model, dither_pu, speed_control, analyses)


def _run_table1(n, seed, turbulence, progress, jobs, turbine_model, dither_pu, speed_control, analyses) -> dict:
    t0 = time.perf_counter()
    sc = draw_scenarios(n, seed, turbulence=turbulence, dither_pu=dither_pu)
    params = DfigParams.for_make(turbine_model, **({"speed_control": speed_control} if speed_control else {}))
    k0 = HISTORY_STEPS - 1
    points = gain_window_points()
    rec = {"theta": None}   # the blade pitch (deg), a SCADA measurement: the ARX's regime
    w, p, states = simulate_dispatch(params, sc.v_mps, sc.dp_pu, sc.cap_pu, state_at=[k0, *points], record=rec)
    pitch = rec["theta"]
    fut = slice(k0, k0 + HORIZON_STEPS)
    dp = gain_step_pu(p[fut], params.p_max_pu)
    # the test at the history's end, and the window peer's: the same test every 30 s of the history
    wins = {k: slice(k, k + HORIZON_STEPS) for k in points}
    point_dp = {k: gain_step_pu(p[win], params.p_max_pu) for k, win in wins.items()}
    plant_dw, *dws = plant_step_responses([(states[k0], sc.v_mps[fut], p[fut], dp)] + [
        (states[k], sc.v_mps[win], p[win], point_dp[k]) for k, win in wins.items()])
    point_dw = dict(zip(wins, dws))
    on = pitch_regime(pitch)
    window = window_gain_errors(point_dw, point_dp, plant_dw, dp, k0, point_on={k: on[k] for k in points},
                                on_k0=on[k0])
    del states
    t_sim = time.perf_counter() - t0
    tasks = ((w[:, j], p[:, j], sc.v_mps[:, j], plant_dw[:, j], float(dp[j]), float(sc.wind_mean_mps[j]),
              float(sc.turbulence_ref[j]), pitch[:, j]) for j in range(n))
    rows = []
    with ProcessPoolExecutor(max_workers=jobs, initializer=_one_blas_thread) as pool:
        for r in pool.map(_evaluate_scenario, tasks, chunksize=4):
            r["gain_window_peer"] = window[len(rows)]
            rows.append(r)  # in scenario order, whatever the number of processes
            if progress:
                progress(len(rows), n, r)
        eff = data_efficiency(w, p, sc.v_mps, rows, pool=pool, pitch=pitch) if analyses else None
    summary = summarise(rows)
    if analyses:
        ext = extrapolation(w, p, sc.v_mps, rows, sc.wind_mean_mps)
        for name in METHODS:
            summary[name]["data_efficiency"] = eff[name]
            summary[name]["extrapolation"] = ext[name]
    return {"scenarios": n, "seed": seed, "turbine_model": turbine_model, "speed_control": params.speed_control,
            "dither_pu": dither_pu,
            "turbulence_ref_range": list(turbulence),
            "wind_mean_range_mps": list(WIND_MEAN_RANGE_MPS), "history_steps": HISTORY_STEPS,
            "horizon_steps": HORIZON_STEPS, "paper": PAPER_TABLE1, "summary": summary,
            "gain_window_peer": summarise_window_gain(window, pitch_on=[r["pitch_on"] for r in rows]),
            "per_scenario": rows, "simulate_s": t_sim, "total_s": time.perf_counter() - t0, "jobs": jobs}


NAMES = {"sdmd": "SDMD, eq. 16 as printed, exp(-a w v)", "sdmd_inverse": "SDMD, exp(-a v/w)",
         "sdmd_multistep": "SDMD eq. 16, A and B by the multi-step (prediction-error) fit",
         "edmd": "EDMD, 100 Gaussian RBF + w", "arx": "ARX on delays of omega, v, P_ref (window and delays by holdout, rows of the pitch regime)",
         "persistence": "hold last omega (reference)"}


def pitch_split_rows(res: dict, short: bool = False) -> list:
    """[(label, by_pitch split)] of every method with one, then the window peers (as a whole and
    from the tests of the step's own regime): the rows of the pitch-split table (short: the
    figure's labels)."""
    s, peer = res["summary"], res.get("gain_window_peer", {})
    rows = [(n.replace("_", "\n") if short else NAMES[n], s[n]["gain_error_by_pitch"])
            for n in METHODS if "gain_error_by_pitch" in s[n]]
    for m in GAIN_WINDOW_MINUTES:
        for key, same in (("by_pitch", False), ("same_pitch_by_pitch", True)):
            bp = peer.get(f"{m}min", {}).get(key)
            if bp:
                label = (f"peer\n{m} min" + ("\nsame pitch" if same else "") if short else
                         f"window peer, last {m} min" + (", tests of the same pitch regime only" if same else ""))
                rows.append((label, bp))
    return rows


def markdown(res: dict) -> str:
    s = res["summary"]
    lines = [f"Table I: {res['scenarios']} scenarios of one {res.get('turbine_model', 'ge_1.5mw')} unit "
             f"(speed_control {res.get('speed_control', 'ge')}), seed {res['seed']}, I_ref "
             f"{res['turbulence_ref_range'][0]}-{res['turbulence_ref_range'][1]}, "
             f"{res['history_steps']}-sample history, {res['horizon_steps']}-step prediction. "
             "RMSE of eq. (30) in p.u. (root of the sum over the horizon); per-step RMS in brackets.",
             "",
             "| method | dim | mean RMSE, eq. 21 (lift once) | median | mean RMSE, re-lifted | paper "
             "| skill vs hold-omega, mean / median | gain error at 1 / 5 / 10 s, median |",
             "|---|---|---|---|---|---|---|---|"]
    paper = {"sdmd": "0.082", "edmd": "0.819"}
    for name in (*METHODS, "persistence"):
        m = s[name]
        lo = m["lift_once"]
        rl = m.get("relift")
        div = f", {lo['diverged']} diverged" if lo["diverged"] else ""
        rl_s = "-"
        if rl:
            rl_s = (f"{rl['mean_rmse_pu']:.4f} ({rl['mean_step_rms_pu']:.5f})" if not rl["diverged"]
                    else f"{rl['diverged']} diverged; median {rl['median_rmse_pu']:.4f}")
        sk = m.get("skill_vs_persistence")
        sk_s = f"{sk['mean']:.2f} / {sk['median']:.2f}" if sk else "-"
        ge = m.get("gain_error")
        ge_s = " / ".join("-" if ge[t]["median"] is None else f"{100 * ge[t]['median']:.0f} %"
                          for t in ge) if ge else "-"
        lines.append(f"| {NAMES[name]} | {m['dim']} | {lo['mean_rmse_pu']:.4f} "
                     f"({lo['mean_step_rms_pu']:.5f}){div} | {lo['median_rmse_pu']:.4f} | {rl_s} | "
                     f"{paper.get(name, '-')} | {sk_s} | {ge_s} |")
    peer = res.get("gain_window_peer")
    if peer:
        lines += ["", f"The window peer: the plant's own response to the same step, tested every "
                  f"{peer['spacing_s']:g} s of the history and averaged over the window (the best one fixed "
                  "curve, which is all a lift-once linear model can answer), against its response at the "
                  "end of the history; and the spread of the window's responses (std / |mean|), medians:", "",
                  "| window | tests | gain error at 1 / 5 / 10 s | spread at 1 / 5 / 10 s |", "|---|---|---|---|"]
        for m in GAIN_WINDOW_MINUTES:
            p = peer[f"{m}min"]
            ge = " / ".join("-" if p[f"{t:g}s"]["median"] is None else f"{100 * p[f'{t:g}s']['median']:.0f} %"
                            for t in GAIN_CHECK_S)
            sp = " / ".join(f"{100 * p['spread_median'][f'{t:g}s']:.0f} %" for t in GAIN_CHECK_S)
            lines.append(f"| last {m} min | {p['tests']} | {ge} | {sp} |")
    if "gain_error_by_pitch" in s["arx"]:
        pct = lambda g: "-" if g["median"] is None else f"{100 * g['median']:.0f} %"  # noqa: E731
        lines += ["", "Gain error split by the pitch loop at the test's step (pitch above "
                  f"{PITCH_ACTIVE_DEG:g} deg: the pitch loop holds the speed and takes back most of the step "
                  "within the 10 s), medians at 1 / 5 / 10 s, with the scenarios scored at 10 s:", "",
                  "| method | pitch off | pitch on |", "|---|---|---|"]
        for label, bp in pitch_split_rows(res):
            lines.append(f"| {label} | " + " | ".join(
                " / ".join(pct(bp[r][f"{t:g}s"]) for t in GAIN_CHECK_S) + f" ({bp[r]['10s']['n']})"
                for r in ("pitch_off", "pitch_on")) + " |")
    if not any(s[name].get("data_efficiency") for name in METHODS):   # the table only
        return "\n".join(lines) + "\n"
    lines += ["", "Median skill vs holding omega with less history (data_efficiency) and across mean-wind "
              "bands (extrapolation: fitted on 6-10 m/s, tested on 10-14 m/s, and the reverse):", "",
              "| method | 1 min | 2 min | 10 min | low to high | high to low |", "|---|---|---|---|---|---|"]
    for name in METHODS:
        de, ex = s[name].get("data_efficiency"), s[name].get("extrapolation")
        if not de:
            continue
        cell = lambda d: "-" if d is None else f"{d['skill_vs_persistence']['median']:.2f}"  # noqa: E731
        lines.append(f"| {NAMES[name]} | " + " | ".join(cell(de[f"{m}min"]) for m in DATA_MINUTES) + " | "
                     + " | ".join(cell(ex[k]) for k in ("low_to_high", "high_to_low")) + " |")
    return "\n".join(lines) + "\n"


def plot_fig9(res: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["per_scenario"]
    x = np.arange(1, len(rows) + 1)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, style in (("sdmd", "o-"), ("sdmd_inverse", "s-"), ("edmd", "^-")):
        e = np.array([r[name]["lift_once"] for r in rows])
        ax.semilogy(x, np.where(np.isfinite(e), e, np.nan), style, ms=3, lw=0.8, label=NAMES[name])
    ax.set_xlabel("scenario")
    ax.set_ylabel("RMSE, eq. (30) [p.u.]")
    ax.set_title("Fig. 9: 10 s rotor-speed prediction error per scenario (eq. 21)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_control_questions(res: dict, path: Path) -> None:
    """Skill against holding omega and the gain error at 1, 5, 10 s, per method (medians); with
    the pitch recorded, also the 10 s gain error split by the pitch at the test's step."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = res["summary"]
    methods = [m for m in METHODS if "gain_error" in s[m]]
    split = all("gain_error_by_pitch" in s[m] for m in methods)
    fig, axes = plt.subplots(1, 3 if split else 2, figsize=(13.5 if split else 9, 3.4))
    a1, a2 = axes[:2]
    x = np.arange(len(methods))
    a1.bar(x, [s[m]["skill_vs_persistence"]["median"] for m in methods])
    a1.axhline(0.0, color="k", lw=0.8)
    a1.set_xticks(x, [m.replace("_", "\n") for m in methods], fontsize=8)
    a1.set_title("skill vs holding omega (median)", fontsize=9)
    # the window peer beside the methods: what one fixed response curve right for the window scores
    peer = res.get("gain_window_peer", {}).get("10min")
    rows = [[s[m]["gain_error"][f"{t:g}s"]["median"] for t in GAIN_CHECK_S] for m in methods]
    labels = [m.replace("_", "\n") for m in methods]
    if peer:
        rows.append([peer[f"{t:g}s"]["median"] for t in GAIN_CHECK_S])
        labels.append("window\npeer")
    x2 = np.arange(len(rows))
    for i, t in enumerate(GAIN_CHECK_S):
        a2.bar(x2 + (i - 1) * 0.25, [100 * (r[i] if r[i] is not None else np.nan) for r in rows], 0.25, label=f"{t:g} s")
    a2.axhline(10.0, color="k", lw=0.8, ls="--")
    a2.set_xticks(x2, labels, fontsize=8)
    a2.set_ylabel("gain error [%]")
    a2.set_title("response to a 0.05 pu P_ref step: |model - plant| / |plant| (median)", fontsize=8)
    a2.legend(fontsize=8)
    if split:   # one curve per window mixes the regimes; the ARX fits the current one's rows
        a3 = axes[2]
        lab3, bp = zip(*pitch_split_rows(res, short=True))
        x3 = np.arange(len(bp))
        for i, reg in enumerate(("pitch_off", "pitch_on")):
            a3.bar(x3 + (i - 0.5) * 0.35, [100 * (b[reg]["10s"]["median"] if b[reg]["10s"]["median"] is not None
                                                  else np.nan) for b in bp], 0.35, label=reg.replace("_", " "))
        a3.set_yscale("log")
        a3.axhline(10.0, color="k", lw=0.8, ls="--")
        a3.set_xticks(x3, lab3, fontsize=8)
        a3.set_ylabel("gain error at 10 s [%]")
        a3.set_title("at 10 s, by the pitch at the step (median)", fontsize=8)
        a3.legend(fontsize=8)
    for a in axes:
        a.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(res: dict, out: Path, beside=()) -> None:
    """table1.json, table1.md and the figures of res in out; each result of ``beside`` (the same
    table on another plant, written to out/<plant>/) adds its summary to table1.json under
    beside.<plant> and its tables to table1.md."""
    from wfc_ros.tools.scenarios import PLANTS
    out.mkdir(parents=True, exist_ok=True)
    doc = dict(res)
    if beside:
        doc["beside"] = {r["plant"]: {k: r[k] for k in ("speed_control", "summary", "gain_window_peer")} for r in beside}
    (out / "table1.json").write_text(json.dumps(doc, indent=1))
    text = markdown(res)
    if res.get("plant"):
        text = f"On {PLANTS[res['plant']]['title']} ({PLANTS[res['plant']]['what']}).\n\n" + text
    for r in beside:
        text += (f"\n## Beside it: Table I on {PLANTS[r['plant']]['title']}\n\n{PLANTS[r['plant']]['what']}; "
                 f"its figures in {r['plant']}/.\n\n" + markdown(r))
    (out / "table1.md").write_text(text)
    plot_fig9(res, out / "fig9_rmse_per_scenario.png")
    plot_control_questions(res, out / "fig_control_questions.png")
