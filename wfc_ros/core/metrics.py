"""Run metrics: frequency nadir, rotor speed distortion (eq. 31) and the delivered response."""
from __future__ import annotations

import numpy as np


def nadir(t_s, frequency_hz) -> tuple[float, float]:
    """Lowest frequency [Hz] and the time it occurs [s]."""
    f = np.asarray(frequency_hz, float)
    i = int(np.argmin(f))
    return float(f[i]), float(np.asarray(t_s, float)[i])


def rotor_speed_distortion(omega_pu: np.ndarray, dt_s: float, signed: bool = False) -> float:
    """gamma of eq. (31) for one unit's samples omega_0..omega_T.

    As printed, (31) averages the signed increments (a drift); model-data.md corrects it to
    the mean of |omega_k+1 - omega_k| / T_s, which is the default here.
    """
    d = np.diff(np.asarray(omega_pu, float), axis=0) / dt_s
    return float(np.mean(d if signed else np.abs(d)))


RESPONSE_CHECK_S = (5.0, 10.0, 30.0)   # delivered_ratio_<n>s: this long after the event


def _gamma(log, first: int, last: int | None = None) -> dict:
    """eq. (31), absolute form, over samples first..last (units weighted by the DFIGs they
    hold), its signed form, per group, and the detrended form: |delta omega| about each unit's
    own linear trend over the window, which tells distortion from a steady deceleration."""
    per_group, weights, gam, sgam, dgam = {}, [], [], [], []
    for gid in sorted(log.groups):
        w = log.group_array(gid, "omega_r_pu")[first:last]   # (samples, units)
        if len(w) < 3:
            return {}
        d = np.diff(w, axis=0) / log.dt_s
        trend = np.polyfit(np.arange(len(w)) * log.dt_s, w, 1)[0]   # slope of each unit
        gam_units = np.mean(np.abs(d), axis=0)
        per_group[str(gid)] = float(np.mean(gam_units))
        weights.append(np.full(w.shape[1], log.turbines_per_unit.get(gid, 1), float))
        gam.append(gam_units)
        sgam.append(np.mean(d, axis=0))
        dgam.append(np.mean(np.abs(d - trend), axis=0))
    wts = np.concatenate(weights)
    avg = lambda x: float(np.average(np.concatenate(x), weights=wts))  # noqa: E731
    return {"all": avg(gam), "signed": avg(sgam), "detrended": avg(dgam), "per_group": per_group}


def farm_rating_mw(log) -> float:
    return float(sum(log.unit_rating_mw[g] * log.group_array(g, "omega_r_pu").shape[1] for g in log.groups))


RATIO_MIN_SHARE = 0.05      # delivered / required only while the requirement is this share of its peak


def deloaded_farm_mw(log) -> np.ndarray | None:
    """The farm's deloaded set-point [MW] per sample when its units hold a reserve, else None."""
    total, held = 0.0, False
    for gid in log.groups:
        pd, pa = log.group_array(gid, "p_deload_pu"), log.group_array(gid, "p_avail_pu")
        if not (np.all(np.isfinite(pd)) and np.all(np.isfinite(pa))):
            return None
        held |= bool(np.any(pd < pa - 1e-9))
        total = total + pd.sum(axis=1) * log.unit_rating_mw[gid]
    return total if held else None


def response(log, kdf_pu_per_hz: float | None = None) -> dict:
    """Support as a TSO meters it, beside what the droop requirement asks, -K_df delta_f W
    (required). Delivered is the farm's output against its deloaded set-point (the available
    power less the reserve) when it holds a reserve, else against its output just before the
    event. Their ratio is None once the requirement has faded below 5 % of its peak (nothing
    is asked then)."""
    t = np.asarray(log.t_s, float)
    p = np.asarray(log.p_wind_mw, float)
    f = np.asarray(log.frequency_hz, float)
    kdf = log.kdf_pu_per_hz if kdf_pu_per_hz is None else kdf_pu_per_hz
    te = log.event_time_s
    if te is None or kdf is None or not np.any(t < te - 1e-9):
        return {}
    i0 = int(np.searchsorted(t, te - 1e-9)) - 1             # the last sample before the event
    f_ref = f[0]                                             # the run starts at nominal frequency
    base = deloaded_farm_mw(log)
    if base is None:
        delivered, reference = p - p[i0], "farm output at the last sample before the event"
    else:
        delivered, reference = p - base, "farm deloaded set-point (available power less the reserve)"
    required = -kdf * (f - f_ref) * farm_rating_mw(log)
    out = {"response_reference": reference,
           "response_t_s": t[i0:].tolist(), "delivered_response_mw": delivered[i0:].tolist(),
           "required_response_mw": required[i0:].tolist()}
    peak = float(np.max(np.abs(required[i0:])))
    for dt_after in RESPONSE_CHECK_S:
        j = int(np.searchsorted(t, te + dt_after - 1e-9))
        key = f"delivered_ratio_{dt_after:g}s"
        ok = j < len(t) and peak > 0 and abs(required[j]) >= RATIO_MIN_SHARE * peak
        out[key] = float(delivered[j] / required[j]) if ok else None
    return out


SETTLE_BAND_HZ = 0.02      # settling: within +/- 20 mHz of the quasi-steady state
SWING_MIN_HZ = 0.01        # a turn of the frequency smaller than this is noise, not a swing
QSS_MIN_WINDOW_S = 30.0    # a quasi-steady state needs this much of the run after the event


def swings(f: np.ndarray, tol: float = SWING_MIN_HZ) -> list[tuple[int, bool]]:
    """(index, is_maximum) of the alternating extrema of f, each turn larger than tol (a
    zigzag filter)."""
    ext, i_ext, up = [], 0, None
    for i in range(1, len(f)):
        if up is None:
            if abs(f[i] - f[0]) > tol:
                up = f[i] > f[0]
                i_ext = i
            continue
        if (f[i] > f[i_ext]) if up else (f[i] < f[i_ext]):
            i_ext = i
        elif abs(f[i] - f[i_ext]) > tol:
            ext.append((i_ext, up))
            up, i_ext = not up, i
    return ext


def frequency_metrics(t_s, frequency_hz, event_time_s: float | None) -> dict:
    """How the frequency comes back after the event: peak, rate of change, quasi-steady state
    (the mean of the last quarter of the post-event window, at least QSS_MIN_WINDOW_S long),
    the time after which it stays within SETTLE_BAND_HZ of it, the largest ratio of a swing
    about it to the swing before, and the second dip: the lowest frequency after the first
    recovery from the nadir (None if it never turns), its time, and its depth below the
    frequency just before the event (0 when it stays above)."""
    t, f = np.asarray(t_s, float), np.asarray(frequency_hz, float)
    i0 = 0 if event_time_s is None else int(np.searchsorted(t, event_time_s - 1e-9))
    tp, fp = t[i0:], f[i0:]
    out = {"peak_hz": float(f.max()), "peak_time_s": float(t[int(np.argmax(f))]),
           "max_rocof_hz_per_s": float(np.max(np.abs(np.diff(f[max(i0 - 1, 0):]))) / (t[1] - t[0])) if len(fp) > 1 else None,
           "qss_frequency_hz": None, "settling_time_s": None, "max_swing_ratio": None, "second_dip_hz": None,
           "second_dip_time_s": None, "second_dip_depth_hz": None}
    ext = swings(fp)
    i_nadir = int(np.argmin(fp))
    later_highs = [i for i, is_max in ext if is_max and i > i_nadir]
    if later_highs:
        j = later_highs[0] + int(np.argmin(fp[later_highs[0]:]))
        f_pre = float(f[i0 - 1]) if i0 > 0 else float(f[0])
        out["second_dip_hz"] = float(fp[j])
        out["second_dip_time_s"] = float(tp[j])
        out["second_dip_depth_hz"] = max(f_pre - float(fp[j]), 0.0)   # below the pre-event frequency
    if len(tp) and tp[-1] - tp[0] >= QSS_MIN_WINDOW_S:
        qss = float(np.mean(fp[tp >= tp[-1] - 0.25 * (tp[-1] - tp[0])]))
        out["qss_frequency_hz"] = qss
        outside = np.nonzero(np.abs(fp - qss) > SETTLE_BAND_HZ)[0]
        if not outside.size:
            out["settling_time_s"] = 0.0
        elif outside[-1] < len(fp) - 1:
            out["settling_time_s"] = float(tp[outside[-1] + 1] - tp[0])
        dev = [abs(fp[i] - qss) for i, _ in ext]
        ratios = [b / a for a, b in zip(dev, dev[1:]) if a > SETTLE_BAND_HZ]
        out["max_swing_ratio"] = float(max(ratios)) if ratios else 0.0
    return out


def energy_not_produced_mwh(log) -> float | None:
    """The energy the farm did not produce against its available power over the run [MWh]:
    the cost of a reserve (and of kinetic energy taken and not given back)."""
    total = 0.0
    for gid in log.groups:
        pa = log.group_array(gid, "p_avail_pu")[:-1]
        pe = log.group_array(gid, "p_e_mean_pu")[1:]   # the mean over step k is sampled at t_k+1
        if not np.all(np.isfinite(pa)):
            return None
        total += float(np.sum(pa - pe)) * log.unit_rating_mw[gid]
    return total * log.dt_s / 3600.0


SUPPORT_ENERGY_S = 10.0     # support_energy_10s_mj: the delivered response integrated over this long
PRE_EVENT_SPEED_S = 5.0     # the rotors' pre-event speed: their mean over this long before the event
RECOVERY_BAND_PU = 0.005    # recovered: the farm's mean rotor speed back within this of the pre-event one


def underspeed_metrics(log) -> dict:
    """Units that the event took below their under-speed protection speed (omega_min, where a
    unit withdraws its support), counted in turbines: those at or above it just before the
    event that went below it after; their turbine-seconds below it and the longest one unit
    stayed there; and apart, the turbines already below it before the event (a rotor at
    omega_min under MPPT, which no policy can take support from)."""
    t = np.asarray(log.t_s, float)
    if log.event_time_s is None or not log.omega_min_pu or not np.any(t < log.event_time_s - 1e-9):
        return {}
    i0 = int(np.searchsorted(t, log.event_time_s - 1e-9)) - 1
    units, unit_s, longest, before = 0, 0.0, 0.0, 0
    for gid in sorted(log.groups):
        w_min = log.omega_min_pu.get(gid)
        if w_min is None:
            return {}
        w = log.group_array(gid, "omega_r_pu")
        n_t = log.turbines_per_unit.get(gid, 1)
        above = w[i0] >= w_min
        below = w[i0 + 1:, above] < w_min                      # (samples after, units above before)
        units += n_t * int(below.any(axis=0).sum())
        unit_s += n_t * float(below.sum()) * log.dt_s
        longest = max(longest, float(below.sum(axis=0).max(initial=0)) * log.dt_s)
        before += n_t * int((~above).sum())
    return {"units_at_underspeed_protection": units, "underspeed_protection_turbine_s": unit_s,
            "underspeed_protection_longest_s": longest, "units_below_omega_min_before_event": before}


def farm_mean_rotor_speed(log) -> np.ndarray:
    """The farm's rotor speed per sample [pu], its units weighted by the DFIGs they hold."""
    num, den = 0.0, 0.0
    for gid in log.groups:
        w = log.group_array(gid, "omega_r_pu")
        n_t = log.turbines_per_unit.get(gid, 1)
        num = num + n_t * w.sum(axis=1)
        den += n_t * w.shape[1]
    return num / den


def recovery_metrics(log, delivered_mw=None) -> dict:
    """The support energy of the first SUPPORT_ENERGY_S after the event [MJ] (the delivered
    response of `response`, integrated), and the rotors' recovery: the time from the event
    until the farm's mean rotor speed, past its lowest point, is back within RECOVERY_BAND_PU
    of its mean over the PRE_EVENT_SPEED_S before the event (None: not within the run)."""
    t = np.asarray(log.t_s, float)
    te = log.event_time_s
    if te is None or not np.any(t < te - 1e-9):
        return {}
    i0 = int(np.searchsorted(t, te - 1e-9)) - 1
    out = {"support_energy_10s_mj": None, "rotor_speed_recovery_time_s": None}
    if delivered_mw is not None:
        d = np.asarray(delivered_mw, float)        # from the last sample before the event on
        j = int(np.searchsorted(t[i0:], te + SUPPORT_ENERGY_S - 1e-9))
        if j < len(d):
            out["support_energy_10s_mj"] = float(np.sum(d[1:j + 1]) * log.dt_s)
    w = farm_mean_rotor_speed(log)
    pre = float(np.mean(w[(t >= te - PRE_EVENT_SPEED_S - 1e-9) & (t < te - 1e-9)]))
    post = w[i0 + 1:]
    lowest = int(np.argmin(post))
    back = np.nonzero(post[lowest:] >= pre - RECOVERY_BAND_PU)[0]
    out["rotor_speed_pre_event_pu"] = pre
    out["rotor_speed_lowest_pu"] = float(post[lowest])
    if back.size:
        out["rotor_speed_recovery_time_s"] = float(t[i0 + 1 + lowest + back[0]] - te)
    return out


def run_metrics(log) -> dict:
    """Metrics of a RunLog (wfc_ros.core.runlog): the nadir (flagged when it is the run's last
    sample: not reached), rotor speed distortion from the event on (eq. 31; before the event
    kept apart), and the delivered response. Units are weighted by the DFIGs they hold, so the
    aggregated and the per-turbine farms report comparable figures."""
    f_min, t_min = nadir(log.t_s, log.frequency_hz)
    f = np.asarray(log.frequency_hz)
    t = np.asarray(log.t_s, float)
    i_event = 0 if log.event_time_s is None else int(np.searchsorted(t, log.event_time_s - 1e-9))
    post, pre = _gamma(log, max(i_event - 1, 0)), (_gamma(log, 0, i_event) if i_event > 2 else {})
    omega_min = min(float(log.group_array(g, "omega_r_pu").min()) for g in log.groups)
    resp = response(log)
    return {
        "nadir_hz": f_min,
        "nadir_time_s": t_min,
        "nadir_at_end": bool(int(np.argmin(f)) == len(f) - 1),
        "rotor_speed_distortion_pu_per_s": post["all"],
        "rotor_speed_distortion_signed_pu_per_s": post["signed"],
        "rotor_speed_distortion_detrended_pu_per_s": post["detrended"],
        "rotor_speed_distortion_per_group_pu_per_s": post["per_group"],
        "rotor_speed_distortion_pre_event_pu_per_s": pre.get("all"),
        "rotor_speed_distortion_from_s": float(t[max(i_event - 1, 0)]),
        "final_frequency_hz": float(f[-1]),
        "min_rotor_speed_pu": omega_min,
        "duration_s": float(t[-1] - t[0]),
        "steps": len(t) - 1,
        "energy_not_produced_mwh": energy_not_produced_mwh(log),
        **frequency_metrics(t, f, log.event_time_s),
        **resp,
        **underspeed_metrics(log),
        **recovery_metrics(log, resp.get("delivered_response_mw")),
    }


def mpc_summary(status: list, dt_s: float = 0.1) -> dict:
    """Tracking, latency, fallback and model statistics of a run's /mpc/status dicts
    (controller.STATUS_FIELDS; a bag's older records lack the model fields)."""
    if not status:
        return {"steps": 0}
    rows = [(s["droop_tracking_error_pu"], s["fallback"], s["fallback_reason"], s["step_time_s"], s["saturated"])
            for s in status]
    err = np.array([abs(r[0]) for r in rows if not r[1] and not r[4]])
    step = np.array([r[3] for r in rows])
    terms = ("omega", "move", "dev", "slack")
    costs = np.array([[s.get(f"cost_{t}", np.nan) for t in terms] for s in status], float)
    costs = costs[np.all(np.isfinite(costs), axis=1) & (costs.sum(axis=1) > 0)]
    shares = costs / costs.sum(axis=1, keepdims=True) if len(costs) else costs
    qp = [s for s in status if not s["fallback"]]
    full = [s for s in qp if not s.get("groups_on_droop_share")]
    rejections = []
    for s in status:
        r = s.get("last_model_rejection", "")
        if r and (not rejections or rejections[-1] != r):
            rejections.append(r)
    last = status[-1]
    return {"steps": len(rows), "fallbacks": int(sum(r[1] for r in rows)),
            "droop_tracking_error_against": "P_MPPT(omega) of each step (the requirement the QP enforces)",
            "fallback_reasons": sorted({r[2] for r in rows if r[1]}),
            "saturated_steps": int(sum(r[4] for r in rows)),
            "max_droop_tracking_error_pu": float(err.max()) if err.size else None,
            "step_time_median_s": float(np.median(step)), "step_time_p99_s": float(np.percentile(step, 99)),
            "cost_share_mean": {t: float(shares[:, i].mean()) for i, t in enumerate(terms)} if len(costs) else None,
            # when the QP first ran (some group modelled), and with every group modelled [s of sim time]
            "first_qp_step_s": qp[0]["step"] * dt_s if qp else None,
            "first_full_qp_step_s": full[0]["step"] * dt_s if full else None,
            "qp_steps_with_groups_on_droop_share": sum(1 for s in qp if s.get("groups_on_droop_share")),
            "models_accepted": int(last.get("models_accepted", 0)),
            "models_rejected": int(last.get("models_rejected", 0)),
            "model_rejections": rejections[-MAX_REASONS:],
            "model_rejections_shown": min(len(rejections), MAX_REASONS)}


MAX_REASONS = 20   # the latest distinct model refusals a summary keeps
