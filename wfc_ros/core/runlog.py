"""The run log: the time series of one run, the same from the graph, the in-process farm and a bag."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GROUP_FIELDS = ("omega_r_pu", "omega_g_pu", "wind_speed_mps", "pitch_deg", "p_mech_pu", "p_e_pu",
                "p_e_mean_pu", "p_mppt_pu", "p_ref_pu", "mode", "p_avail_pu", "p_deload_pu")


@dataclass
class RunLog:
    """Time series of one run: index i is the sample at t_i = i dt (i = 0 is the initial state)."""
    dt_s: float
    t_s: list = field(default_factory=list)
    frequency_hz: list = field(default_factory=list)
    p_wind_mw: list = field(default_factory=list)
    groups: dict = field(default_factory=dict)      # gid -> {field: list of arrays}
    unit_rating_mw: dict = field(default_factory=dict)  # gid -> MW per unit
    turbines_per_unit: dict = field(default_factory=dict)
    omega_min_pu: dict = field(default_factory=dict)    # gid -> the speed below which a unit withdraws support
    event_time_s: float | None = None     # the disturbance (load step), where the metrics start
    kdf_pu_per_hz: float | None = None    # the droop requirement the run is metered against

    def add_grid(self, t: float, f: float, p_wind: float):
        self.t_s.append(t)
        self.frequency_hz.append(f)
        self.p_wind_mw.append(p_wind)

    def add_group(self, gid: int, sample: dict):
        g = self.groups.setdefault(gid, {k: [] for k in GROUP_FIELDS})
        for k in GROUP_FIELDS:
            g[k].append(np.asarray(sample[k], dtype=float))

    def group_array(self, gid: int, name: str) -> np.ndarray:
        """(samples, units) array of one field."""
        return np.vstack(self.groups[gid][name])

    def arrays(self) -> dict:
        """Flat dict of numpy arrays (for npz / CSV / plots)."""
        out = {"t_s": np.asarray(self.t_s), "frequency_hz": np.asarray(self.frequency_hz),
               "p_wind_mw": np.asarray(self.p_wind_mw)}
        for gid in sorted(self.groups):
            for k in GROUP_FIELDS:
                out[f"g{gid}_{k}"] = self.group_array(gid, k)
        return out
