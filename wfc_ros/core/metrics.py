"""Run metrics: frequency nadir and rotor speed distortion (eq. 31)."""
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


def run_metrics(log) -> dict:
    """Metrics of a RunLog (sim_nodes.farm.RunLog); units are weighted by the DFIGs they hold,
    so the aggregated and the per-turbine farms report comparable figures."""
    f_min, t_min = nadir(log.t_s, log.frequency_hz)
    per_group, per_group_signed, weights_all, gam_all, sgam_all = {}, {}, [], [], []
    omega_min = np.inf
    for gid in sorted(log.groups):
        w = log.group_array(gid, "omega_r_pu")  # (samples, units)
        d = np.diff(w, axis=0) / log.dt_s
        gam_units = np.mean(np.abs(d), axis=0)
        sgam_units = np.mean(d, axis=0)
        tpu = log.turbines_per_unit.get(gid, 1)
        per_group[str(gid)] = float(np.mean(gam_units))
        per_group_signed[str(gid)] = float(np.mean(sgam_units))
        weights_all.append(np.full(w.shape[1], tpu, float))
        gam_all.append(gam_units)
        sgam_all.append(sgam_units)
        omega_min = min(omega_min, float(w.min()))
    wts = np.concatenate(weights_all)
    f = np.asarray(log.frequency_hz)
    return {
        "nadir_hz": f_min,
        "nadir_time_s": t_min,
        "rotor_speed_distortion_pu_per_s": float(np.average(np.concatenate(gam_all), weights=wts)),
        "rotor_speed_distortion_signed_pu_per_s": float(np.average(np.concatenate(sgam_all), weights=wts)),
        "rotor_speed_distortion_per_group_pu_per_s": per_group,
        "final_frequency_hz": float(f[-1]),
        "min_rotor_speed_pu": omega_min,
        "duration_s": float(log.t_s[-1] - log.t_s[0]),
        "steps": len(log.t_s) - 1,
    }


def mpc_summary(status: list) -> dict:
    """Tracking, latency and fallback statistics of a run's MPC statuses (dicts or MpcResult)."""
    as_dicts = bool(status) and isinstance(status[0], dict)
    rows = []
    for s in status:
        if as_dicts:
            rows.append((s["droop_tracking_error_pu"], s["fallback"], s["fallback_reason"],
                         s["step_time_s"], s["solve_time_s"], s["saturated"]))
        else:
            rows.append((s.tracking_error_pu, bool(s.fallback), s.fallback, s.solve_s, s.solve_s, s.saturated))
    if not rows:
        return {"steps": 0}
    err = np.array([abs(r[0]) for r in rows if not r[1] and not r[5]])
    step = np.array([r[3] for r in rows])
    return {"steps": len(rows), "fallbacks": int(sum(r[1] for r in rows)),
            "fallback_reasons": sorted({r[2] for r in rows if r[1]}),
            "saturated_steps": int(sum(r[5] for r in rows)),
            "max_droop_tracking_error_pu": float(err.max()) if err.size else None,
            "step_time_median_s": float(np.median(step)), "step_time_p99_s": float(np.percentile(step, 99))}
