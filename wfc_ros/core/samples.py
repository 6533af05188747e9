"""The rules a measured sample (t, omega, P_ref, v) must pass before it enters a fit: one
definition for the batch fit (sdmd.clean_samples) and the online identifier."""
from __future__ import annotations

import math

OMEGA_RANGE_PU = (0.3, 2.0)
P_RANGE_PU = (-0.5, 2.0)


def sample_problem(t_s: float, omega: float, p_ref: float, v: float, last_t_s: float | None,
                   omega_range=OMEGA_RANGE_PU, p_range=P_RANGE_PU) -> tuple[str, str] | None:
    """(counter, reason) of the first rule a sample breaks, or None if it is usable.

    Counters: rejected_nonfinite, rejected_range (omega or P_ref), rejected_wind (v <= 0),
    rejected_stamp (a stamp not after the last usable one)."""
    if not all(math.isfinite(x) for x in (t_s, omega, p_ref, v)):
        return "rejected_nonfinite", "non-finite value"
    if not (omega_range[0] <= omega <= omega_range[1] and p_range[0] <= p_ref <= p_range[1]):
        return "rejected_range", f"out of range (omega {omega}, P_ref {p_ref})"
    if v <= 0.0:
        return "rejected_wind", f"wind {v} m/s <= 0"
    if last_t_s is not None and t_s <= last_t_s:
        return "rejected_stamp", f"stamp {t_s} not after {last_t_s}"
    return None
