"""Hub wind per unit: Weibull mean (or each turbine's own, from a wake model), IEC 61400-1
normal turbulence about it, Kaimal spectrum.

Each unit's series is periodic (FFT synthesis over ``period_s``), sampled at the control
step and seeded from (seed, group_id, unit index), so any node that is restarted
reproduces exactly the wind it would have seen.
"""
from __future__ import annotations

import numpy as np

from wfc_ros.core.params import Param

WIND_PARAMS = (
    Param("wind_mean_mps", 9.0, "m/s", "mean hub wind of the group; 0 draws it from the Weibull below", "paper Fig. 10 (three different winds); our values", lo=0.0, hi=25.0),
    Param("wind_means_mps", [0.0], "m/s", "mean hub wind of each turbine of the group, n_turbines values (a wake model's, e.g. `wfc wake`); [0.0] = none: wind_mean_mps for every one. An aggregated group takes their mean", "a layout scenario's recorded wake winds", lo=0.0),
    Param("wind_weibull_scale_mps", 9.6, "m/s", "Weibull scale c of the mean wind (IEC class II: 2 V_ave / sqrt(pi))", "model-data.md", lo=0.1),
    Param("wind_weibull_shape", 2.0, "", "Weibull shape k", "model-data.md", lo=0.1),
    Param("turbulence_ref", 0.14, "", "IEC reference turbulence intensity I_ref (A 0.16, B 0.14, C 0.12); 0 = steady wind", "IEC 61400-1 ed. 3", lo=0.0, hi=0.5),
    Param("hub_height_m", 80.0, "m", "hub height (GE 1.5 MW)", "GE 1.5sle data sheet", lo=10.0),
    Param("wind_period_s", 3600.0, "s", "length after which a synthesised series repeats", "our choice", lo=60.0),
    Param("wind_min_mps", 3.0, "m/s", "the series is floored here (cut-in)", "GE cut-in 3 m/s", lo=0.5),
    Param("wind_measurement_lag_steps", 0, "steps", "the published hub wind of step k is the wind of step k - lag (0: the wind the rotor meets over [t_k, t_k+1], the pairing the models are fitted on)", "our choice; a lagging anemometer is modelled with 1 or more", lo=0, hi=100),
)


def weibull_mean(rng: np.random.Generator, scale_mps: float, shape: float) -> float:
    return float(scale_mps * rng.weibull(shape))


def turbulence_sigma_mps(v_mean: float, i_ref: float) -> float:
    """IEC 61400-1 normal turbulence model: sigma = I_ref (0.75 V_hub + 5.6)."""
    return i_ref * (0.75 * v_mean + 5.6)


def kaimal_series(rng: np.random.Generator, n: int, dt: float, v_mean: float, sigma: float,
                  hub_height_m: float) -> np.ndarray:
    """Zero-mean periodic longitudinal turbulence of length n with a Kaimal spectrum.

    S(f) = 4 sigma^2 (L/V) / (1 + 6 f L/V)^(5/3), L = 8.1 Lambda, Lambda = 0.7 min(z, 60 m).
    Random-phase synthesis, then scaled to the exact sigma.
    """
    if sigma <= 0.0:
        return np.zeros(n)
    lam1 = 0.7 * min(hub_height_m, 60.0)
    length = 8.1 * lam1
    f = np.fft.rfftfreq(n, dt)[1:]
    s = 4.0 * sigma ** 2 * (length / v_mean) / (1.0 + 6.0 * f * length / v_mean) ** (5.0 / 3.0)
    df = 1.0 / (n * dt)
    amp = np.sqrt(s * df / 2.0) * n  # two-sided amplitude for irfft normalisation
    spec = np.zeros(n // 2 + 1, dtype=complex)
    spec[1:] = amp * np.exp(2j * np.pi * rng.random(f.size))
    if n % 2 == 0:
        spec[-1] = spec[-1].real
    x = np.fft.irfft(spec, n)
    std = x.std()
    return x * (sigma / std) if std > 0 else x


def unit_means_mps(values: dict, n_units: int) -> np.ndarray | None:
    """Each unit's mean wind from ``wind_means_mps`` (one per turbine; an aggregated unit takes
    their mean), None when it is [0.0] (none); ValueError unless it has n_turbines values."""
    means = [float(x) for x in values.get("wind_means_mps") or ()]
    if not means or means == [0.0]:
        return None
    if len(means) != values["n_turbines"]:
        raise ValueError(f"wind_means_mps has {len(means)} values, expected one per turbine "
                         f"(n_turbines {values['n_turbines']})")
    return np.array(means) if n_units == len(means) else np.full(n_units, float(np.mean(means)))


class WindField:
    """Wind of the n units of one group, indexed by control step k."""

    def __init__(self, values: dict, dt: float, seed: int, group_id: int, n_units: int):
        self.dt = dt
        self.n_units = n_units
        n = int(round(values["wind_period_s"] / dt))
        ss = np.random.SeedSequence([int(seed), int(group_id)])
        rng_mean = np.random.default_rng(ss.spawn(1)[0])
        means = unit_means_mps(values, n_units)
        if means is None:
            mean = values["wind_mean_mps"]
            if mean <= 0.0:
                mean = weibull_mean(rng_mean, values["wind_weibull_scale_mps"], values["wind_weibull_shape"])
            means = np.full(n_units, mean)
        self.means_mps = means
        self.mean_mps = float(np.mean(means))
        self.series = np.empty((n, n_units))
        for j in range(n_units):
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(group_id), j, 7]))
            sigma = turbulence_sigma_mps(means[j], values["turbulence_ref"])
            self.series[:, j] = means[j] + kaimal_series(rng, n, dt, means[j], sigma, values["hub_height_m"])
        np.maximum(self.series, values["wind_min_mps"], out=self.series)

    def at_step(self, k: int) -> np.ndarray:
        return self.series[k % self.series.shape[0]]
